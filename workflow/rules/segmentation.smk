# Stage 2 (docs/segmentation.md): foreground masks of the RGB and IR views, per (subject, action, chunk).


rule segmentation:
    input:
        capture=capture_dir,
    output:
        segmentation=directory("results/{subject}/{action}/segmentation/{chunk}"),
    log:
        "logs/{subject}/{action}/segmentation/{chunk}.log",
    benchmark:
        "results/benchmarks/{subject}/{action}/segmentation/{chunk}.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=2000,
    params:
        frames=chunk_frames,
        settings=lookup(within=config, dpath="segmentation"),
    script:
        "../scripts/segmentation.py"
