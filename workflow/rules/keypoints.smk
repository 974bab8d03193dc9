# Stages 6 and 7 (DESIGN §1): 2D keypoints of every RGB view and their triangulation, per (subject, action, chunk).


rule keypoints2d:
    input:
        capture=capture_dir,
    output:
        keypoints=directory("results/{subject}/{action}/keypoints2d/{chunk}"),
    log:
        "logs/{subject}/{action}/keypoints2d/{chunk}.log",
    benchmark:
        "results/benchmarks/{subject}/{action}/keypoints2d/{chunk}.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=2000,
    params:
        frames=chunk_frames,
        settings=lookup(within=config, dpath="keypoints"),
    script:
        "../scripts/keypoints2d.py"


rule triangulate:
    input:
        keypoints="results/{subject}/{action}/keypoints2d/{chunk}",
        cameras=calibration_file,
    output:
        keypoints3d=directory("results/{subject}/{action}/keypoints3d/{chunk}"),
    log:
        "logs/{subject}/{action}/triangulate/{chunk}.log",
    benchmark:
        "results/benchmarks/{subject}/{action}/triangulate/{chunk}.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=2000,
    params:
        frames=chunk_frames,
        settings=lookup(within=config, dpath="triangulation"),
        seed=lookup(within=config, dpath="seed"),
    script:
        "../scripts/triangulate.py"
