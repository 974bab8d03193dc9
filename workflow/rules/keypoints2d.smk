# Stage 6 (docs/keypoints2d.md): 2D keypoints of every RGB view, per (subject, action, chunk).


rule keypoints2d:
    input:
        capture=capture_dir,
        checked="results/{subject}/{action}/capture_check/{chunk}.json",
    output:
        keypoints2d=directory("results/{subject}/{action}/keypoints2d/{chunk}"),
    log:
        "logs/{subject}/{action}/keypoints2d/{chunk}.log",
    benchmark:
        "results/benchmarks/{subject}/{action}/keypoints2d/{chunk}.tsv"
    group:
        "capture"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=measured_mem_mb("keypoints2d"),
        runtime=measured_runtime("keypoints2d"),
    params:
        frames=chunk_frames,
        settings=lookup(within=config, dpath="keypoints2d"),
    script:
        "../scripts/keypoints2d.py"
