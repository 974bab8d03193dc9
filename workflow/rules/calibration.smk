# Stage 1 (docs/calibration.md): calibration of the rig, once per calibration session.


rule calibration:
    input:
        session=calibration_session,
    output:
        cameras="results/calibration/{session}/cameras.json",
        intri="results/calibration/{session}/intri.yml",
        extri="results/calibration/{session}/extri.yml",
        report=report(
            "results/calibration/{session}/report.json",
            caption="../report/calibration.rst",
            category="01 Calibration",
            labels={"session": "{session}", "file": "report"},
        ),
    log:
        "logs/calibration/{session}.log",
    benchmark:
        "results/benchmarks/calibration/{session}.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=measured_mem_mb("calibration"),
        runtime=measured_runtime("calibration"),
    params:
        settings=lookup(within=config, dpath="calibration"),
    script:
        "../scripts/calibration.py"
