# Input checks of a capture (docs/architecture.md, capture layout): every view present, readable and of the rig's
# resolution, per chunk.


rule capture_check:
    input:
        capture=capture_dir,
    output:
        report="results/{subject}/{action}/capture_check/{chunk}.json",
    log:
        "logs/{subject}/{action}/capture_check/{chunk}.log",
    conda:
        "../../envs/smplxlite.yaml"
    params:
        frames=chunk_frames,
        decode=lookup(within=config, dpath="capture_check/decode"),
    script:
        "../scripts/capture_check.py"
