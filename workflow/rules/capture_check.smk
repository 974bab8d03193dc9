# Input checks of a capture (docs/architecture.md, capture layout): every view present, readable and of the rig's
# resolution, per chunk.


rule capture_check:
    input:
        capture=capture_dir,
    output:
        report="results/{subject}/{action}/capture_check/{chunk}.json",
    log:
        "logs/{subject}/{action}/capture_check/{chunk}.log",
    benchmark:
        "results/benchmarks/{subject}/{action}/capture_check/{chunk}.tsv"
    group:
        "capture"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=measured_mem_mb("capture_check"),
        runtime=measured_runtime("capture_check"),
    params:
        frames=chunk_frames,
        # the size and time of the chunk's view files: a rewritten image reruns this check and the chunk's chain
        files=chunk_files_fingerprint,
        decode=lookup(within=config, dpath="capture_check/decode"),
    script:
        "../scripts/capture_check.py"
