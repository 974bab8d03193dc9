# Stage 0 (docs/synthetic.md): the embedded synthetic capture, generated captures with ground truth and their
# calibration session.


rule synthetic_capture:
    input:
        body_model=body_model_file("anny"),
    output:
        capture=report(
            directory(SYNTHETIC_CAPTURE),
            patterns=["{sheet,contact_sheet}.png"],
            caption="../report/capture.rst",
            category="00 Capture",
            subcategory="{subject}",
            labels={
                "subject": "{subject}",
                "action": "{action}",
                "figure": "contact sheet",
            },
        ),
    log:
        "logs/synthetic/{subject}/{action}.log",
    benchmark:
        "results/benchmarks/synthetic/{subject}/{action}.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=measured_mem_mb("synthetic_capture"),
        runtime=measured_runtime("synthetic_capture"),
    params:
        settings=lookup(within=config, dpath="synthetic"),
        seed=lookup(within=config, dpath="seed"),
        frames=action_frames,
    script:
        "../scripts/synthetic_capture.py"


rule synthetic_calibration:
    output:
        calibration=directory(SYNTHETIC_CALIBRATION),
    log:
        "logs/synthetic/calibration.log",
    benchmark:
        "results/benchmarks/synthetic/calibration.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=measured_mem_mb("synthetic_calibration"),
        runtime=measured_runtime("synthetic_calibration"),
    params:
        settings=lookup(within=config, dpath="synthetic"),
        seed=lookup(within=config, dpath="seed"),
    script:
        "../scripts/synthetic_calibration.py"
