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
    group:
        "capture"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=measured_mem_mb("stereo"),
        runtime=measured_runtime("stereo"),
    params:
        frames=chunk_frames,
        settings=lookup(within=config, dpath="stereo"),
    script:
        "../scripts/stereo.py"
