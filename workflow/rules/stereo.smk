# Stage 3 (docs/stereo.md): IR stereo depth and confidence per pair, per (subject, action, chunk).


rule stereo:
    input:
        capture=capture_dir,
        segmentation="results/{subject}/{action}/segmentation/{chunk}",
        cameras=calibration_file,
    output:
        stereo=directory("results/{subject}/{action}/stereo/{chunk}"),
    log:
        "logs/{subject}/{action}/stereo/{chunk}.log",
    benchmark:
        "results/benchmarks/{subject}/{action}/stereo/{chunk}.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=3000,
    params:
        frames=chunk_frames,
        settings=lookup(within=config, dpath="stereo"),
    script:
        "../scripts/stereo.py"
