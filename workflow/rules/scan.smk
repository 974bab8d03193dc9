# Stage 4 (docs/scan.md): Poisson scans from the fused depth maps, per (subject, action, chunk).


rule scan:
    input:
        stereo="results/{subject}/{action}/stereo/{chunk}",
    output:
        scan=directory("results/{subject}/{action}/scan/{chunk}"),
    log:
        "logs/{subject}/{action}/scan/{chunk}.log",
    benchmark:
        "results/benchmarks/{subject}/{action}/scan/{chunk}.tsv"
    group:
        "capture"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=measured_mem_mb("scan"),
        runtime=measured_runtime("scan"),
    params:
        frames=chunk_frames,
        settings=lookup(within=config, dpath="scan"),
    script:
        "../scripts/scan.py"
