# Stage 6 (docs/keypoints2d.md): 2D keypoints of every RGB view, per (subject, action, chunk).


rule keypoints2d:
    input:
        capture=capture_dir,
    output:
        keypoints2d=directory("results/{subject}/{action}/keypoints2d/{chunk}"),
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
        settings=lookup(within=config, dpath="keypoints2d"),
    script:
        "../scripts/keypoints2d.py"
