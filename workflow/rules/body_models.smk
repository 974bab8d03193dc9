# Body models (DESIGN §4): the open default converted from anny, or the user's own SMPL-X file, and the Lite
# model of either (stage 9).


rule convert_anny_body_model:
    output:
        model="resources/body_models/anny/model.npz",
        report="resources/body_models/anny/conversion.json",
    log:
        "logs/body_models/convert_anny.log",
    benchmark:
        "results/benchmarks/body_models/convert_anny.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=6000,
    params:
        settings=lookup(within=config, dpath="body_model/anny"),
        seed=lookup(within=config, dpath="seed"),
    script:
        "../scripts/convert_anny.py"


rule convert_smplx_body_model:
    input:
        smplx=smplx_source_file,
    output:
        model="resources/body_models/smplx/model.npz",
    log:
        "logs/body_models/convert_smplx.log",
    benchmark:
        "results/benchmarks/body_models/convert_smplx.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=4000,
    params:
        regions=lookup(within=config, dpath="body_model/smplx/regions"),
        num_expression=lookup(within=config, dpath="body_model/smplx/num_expression"),
        hidden_directions=lookup(
            within=config, dpath="body_model/smplx/hidden_directions"
        ),
    script:
        "../scripts/convert_smplx.py"


rule lite_body_model:
    input:
        model="resources/body_models/{model}/model.npz",
    output:
        model="resources/body_models/{model}_lite/model.npz",
        report="resources/body_models/{model}_lite/lite.json",
    log:
        "logs/body_models/{model}_lite.log",
    benchmark:
        "results/benchmarks/body_models/{model}_lite.tsv"
    wildcard_constraints:
        model="[a-z0-9]+",
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=4000,
    params:
        settings=lookup(within=config, dpath="lite"),
    script:
        "../scripts/lite_body_model.py"
