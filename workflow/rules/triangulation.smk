# Stage 7 (docs/triangulation.md): 3D keypoints by RANSAC triangulation, per (subject, action, chunk).


rule triangulation:
    input:
        keypoints2d="results/{subject}/{action}/keypoints2d/{chunk}",
        cameras=calibration_file,
    output:
        triangulation=directory("results/{subject}/{action}/triangulation/{chunk}"),
    log:
        "logs/{subject}/{action}/triangulation/{chunk}.log",
    benchmark:
        "results/benchmarks/{subject}/{action}/triangulation/{chunk}.tsv"
    group:
        "capture"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=measured_mem_mb("triangulation"),
        runtime=measured_runtime("triangulation"),
    params:
        frames=chunk_frames,
        settings=lookup(within=config, dpath="triangulation"),
        seed=lookup(within=config, dpath="seed"),
    script:
        "../scripts/triangulation.py"
