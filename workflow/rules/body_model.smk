# Body models (docs/body_models.md): the open default converted from anny, or the user's own SMPL-X file.


rule body_model_anny:
    output:
        model="resources/body_models/anny/model.npz",
        report="resources/body_models/anny/conversion.json",
    log:
        "logs/body_model/anny.log",
    benchmark:
        "results/benchmarks/body_model/anny.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=measured_mem_mb("body_model_anny"),
        runtime=measured_runtime("body_model_anny"),
    params:
        settings=lookup(within=config, dpath="body_model/anny"),
        seed=lookup(within=config, dpath="seed"),
    script:
        "../scripts/body_model_anny.py"


rule body_model_smplx:
    input:
        smplx=smplx_source_file,
    output:
        model="resources/body_models/smplx/model.npz",
    log:
        "logs/body_model/smplx.log",
    benchmark:
        "results/benchmarks/body_model/smplx.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=measured_mem_mb("body_model_smplx"),
        runtime=measured_runtime("body_model_smplx"),
    params:
        regions=lookup(within=config, dpath="body_model/smplx/regions"),
        num_expression=lookup(within=config, dpath="body_model/smplx/num_expression"),
        hidden_directions=lookup(
            within=config, dpath="body_model/smplx/hidden_directions"
        ),
    script:
        "../scripts/body_model_smplx.py"
