# Stage 1 (docs/calibration.md): calibration of the rig, once per calibration session.


rule calibration:
    input:
        session=calibration_session,
    output:
        cameras="results/calibration/{session}/cameras.json",
        intri="results/calibration/{session}/intri.yml",
        extri="results/calibration/{session}/extri.yml",
        report="results/calibration/{session}/report.json",
    log:
        "logs/calibration/{session}.log",
    benchmark:
        "results/benchmarks/calibration/{session}.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=3000,
    params:
        settings=lookup(within=config, dpath="calibration"),
    script:
        "../scripts/calibration.py"
