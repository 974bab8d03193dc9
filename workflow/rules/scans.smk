# Stages 2 to 4 (DESIGN §1): segmentation, IR stereo depth and scans, per (subject, action, chunk of frames).


rule segment:
    input:
        capture=capture_dir,
    output:
        masks=directory("results/{subject}/{action}/masks/{chunk}"),
    log:
        "logs/{subject}/{action}/segment/{chunk}.log",
    benchmark:
        "results/benchmarks/{subject}/{action}/segment/{chunk}.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=2000,
    params:
        frames=chunk_frames,
        settings=lookup(within=config, dpath="segmentation"),
    script:
        "../scripts/segment.py"


rule stereo_depth:
    input:
        capture=capture_dir,
        masks="results/{subject}/{action}/masks/{chunk}",
        cameras=calibration_file,
    output:
        depth=directory("results/{subject}/{action}/depth/{chunk}"),
    log:
        "logs/{subject}/{action}/stereo_depth/{chunk}.log",
    benchmark:
        "results/benchmarks/{subject}/{action}/stereo_depth/{chunk}.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=3000,
    params:
        frames=chunk_frames,
        settings=lookup(within=config, dpath="stereo"),
    script:
        "../scripts/stereo_depth.py"


rule scan:
    input:
        depth="results/{subject}/{action}/depth/{chunk}",
    output:
        scans=directory("results/{subject}/{action}/scans/{chunk}"),
    log:
        "logs/{subject}/{action}/scan/{chunk}.log",
    benchmark:
        "results/benchmarks/{subject}/{action}/scan/{chunk}.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=4000,
    params:
        frames=chunk_frames,
        settings=lookup(within=config, dpath="scan"),
    script:
        "../scripts/scan.py"
