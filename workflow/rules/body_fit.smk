# Stage 8 (docs/body_fit.md): the subject's shape from the 3D keypoints of its training actions, then the body model
# fitted to the 3D and 2D keypoints of each whole action with that shape (body_fit.subject_shape; false: a shape per
# action, and no body_shape job).


rule body_shape:
    input:
        triangulation=shape_chunks("results/{subject}/{action}/triangulation/{chunk}"),
        keypoints2d=shape_chunks("results/{subject}/{action}/keypoints2d/{chunk}"),
        cameras=shape_calibrations,
        body_model=body_model_file(),
    output:
        shape="results/{subject}/body_shape.json",
    log:
        "logs/{subject}/body_shape.log",
    benchmark:
        "results/benchmarks/{subject}/body_shape.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    threads: 2
    resources:
        mem_mb=measured_mem_mb("body_shape"),
        runtime=measured_runtime("body_shape"),
    params:
        calibrations=shape_calibration_of_actions,
        settings=lookup(within=config, dpath="body_fit"),
        device=lookup(within=config, dpath="device"),
    script:
        "../scripts/body_shape.py"


rule body_fit:
    input:
        triangulation=action_chunks("results/{subject}/{action}/triangulation/{chunk}"),
        keypoints2d=action_chunks("results/{subject}/{action}/keypoints2d/{chunk}"),
        cameras=calibration_file,
        body_model=body_model_file(),
        subject_shape=subject_shape_file,
    output:
        body_fit=report(
            directory("results/{subject}/{action}/body_fit"),
            patterns=["{table,summary}.tsv"],
            caption="../report/body_fit.rst",
            category="08 Body fit",
            subcategory="{subject}",
            labels={
                "subject": "{subject}",
                "action": "{action}",
                "table": "per frame",
            },
        ),
    log:
        "logs/{subject}/{action}/body_fit.log",
    benchmark:
        "results/benchmarks/{subject}/{action}/body_fit.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    threads: 2
    resources:
        mem_mb=measured_mem_mb("body_fit"),
        runtime=measured_runtime("body_fit"),
    params:
        frames=action_frames,
        settings=lookup(within=config, dpath="body_fit"),
        device=lookup(within=config, dpath="device"),
    script:
        "../scripts/body_fit.py"
