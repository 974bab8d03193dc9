# Stage 9 (docs/lite.md): the SMPLX-Lite model of a body model, once per model.


rule lite:
    input:
        model="resources/body_models/{model}/model.npz",
    output:
        model="resources/body_models/{model}_lite/model.npz",
        report="resources/body_models/{model}_lite/lite.json",
    log:
        "logs/lite/{model}.log",
    benchmark:
        "results/benchmarks/lite/{model}.tsv"
    wildcard_constraints:
        model="[a-z0-9]+",
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=measured_mem_mb("lite"),
        runtime=measured_runtime("lite"),
    params:
        settings=lookup(within=config, dpath="lite"),
    script:
        "../scripts/lite.py"
