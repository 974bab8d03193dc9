# Stage 2 (docs/segmentation.md): foreground masks of the RGB and IR views, per (subject, action, chunk).


rule segmentation:
    input:
        capture=capture_dir,
        checked="results/{subject}/{action}/capture_check/{chunk}.json",
    output:
        segmentation=directory("results/{subject}/{action}/segmentation/{chunk}"),
    log:
        "logs/{subject}/{action}/segmentation/{chunk}.log",
    benchmark:
        "results/benchmarks/{subject}/{action}/segmentation/{chunk}.tsv"
    group:
        "capture"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=measured_mem_mb("segmentation"),
        runtime=measured_runtime("segmentation"),
    params:
        frames=chunk_frames,
        settings=lookup(within=config, dpath="segmentation"),
    script:
        "../scripts/segmentation.py"
