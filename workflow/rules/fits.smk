# Stage 8 (DESIGN §1): the body model fitted to the 3D and 2D keypoints of a whole action.


rule body_fit:
    input:
        keypoints3d=action_chunks("results/{subject}/{action}/keypoints3d/{chunk}"),
        keypoints2d=action_chunks("results/{subject}/{action}/keypoints2d/{chunk}"),
        cameras=calibration_file,
        body_model=body_model_file(),
    output:
        fit=directory("results/{subject}/{action}/body_fit"),
    log:
        "logs/{subject}/{action}/body_fit.log",
    benchmark:
        "results/benchmarks/{subject}/{action}/body_fit.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    threads: 2
    resources:
        mem_mb=6000,
    params:
        frames=action_frames,
        settings=lookup(within=config, dpath="fit"),
        device=lookup(within=config, dpath="device"),
    script:
        "../scripts/body_fit.py"
