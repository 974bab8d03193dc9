# Input checks of a capture (DESIGN §4): every view present, readable and of the rig's resolution, per chunk.


rule check_capture:
    input:
        capture=capture_dir,
    output:
        report="results/{subject}/{action}/capture_check/{chunk}.json",
    log:
        "logs/{subject}/{action}/check_capture/{chunk}.log",
    conda:
        "../../envs/smplxlite.yaml"
    params:
        frames=chunk_frames,
        decode=lookup(within=config, dpath="capture_check/decode"),
    script:
        "../scripts/check_capture.py"
