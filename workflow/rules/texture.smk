# Stages 5 and 11 (docs/texture.md): textured scans and Lite-D textures per (subject, action, chunk), and each
# subject's mean Lite-D texture over its training actions.


rule scan_texture:
    input:
        capture=capture_dir,
        cameras=calibration_file,
        segmentation="results/{subject}/{action}/segmentation/{chunk}",
        scan="results/{subject}/{action}/scan/{chunk}",
    output:
        scan_textured=report(
            directory("results/{subject}/{action}/scan_textured/{chunk}"),
            patterns=["{table,summary}.tsv"],
            caption="../report/scan_texture.rst",
            category="05 Textured scans",
            subcategory="{subject}",
            labels={"subject": "{subject}", "action": "{action}", "chunk": "{chunk}"},
        ),
    log:
        "logs/{subject}/{action}/scan_texture/{chunk}.log",
    benchmark:
        "results/benchmarks/{subject}/{action}/scan_texture/{chunk}.tsv"
    group:
        "capture"
    conda:
        "../../envs/smplxlite.yaml"
    threads: 2
    resources:
        mem_mb=measured_mem_mb("scan_texture"),
        runtime=measured_runtime("scan_texture"),
    params:
        frames=chunk_frames,
        settings=lookup(within=config, dpath="texture"),
        device=lookup(within=config, dpath="device"),
    script:
        "../scripts/scan_texture.py"


rule lited_texture:
    input:
        capture=capture_dir,
        cameras=calibration_file,
        segmentation="results/{subject}/{action}/segmentation/{chunk}",
        lited="results/{subject}/{action}/lited/{chunk}",
    output:
        lited_textured=report(
            directory("results/{subject}/{action}/lited_textured/{chunk}"),
            patterns=["{table,summary}.tsv"],
            caption="../report/lited_texture.rst",
            category="11 Lite-D textures",
            subcategory="{subject}",
            labels={"subject": "{subject}", "action": "{action}", "chunk": "{chunk}"},
        ),
    log:
        "logs/{subject}/{action}/lited_texture/{chunk}.log",
    benchmark:
        "results/benchmarks/{subject}/{action}/lited_texture/{chunk}.tsv"
    group:
        "fit"
    conda:
        "../../envs/smplxlite.yaml"
    threads: 2
    resources:
        mem_mb=measured_mem_mb("lited_texture"),
        runtime=measured_runtime("lited_texture"),
    params:
        frames=chunk_frames,
        settings=lookup(within=config, dpath="texture"),
        device=lookup(within=config, dpath="device"),
    script:
        "../scripts/lited_texture.py"


rule mean_texture:
    input:
        lited_textured=training_chunks(
            "results/{subject}/{action}/lited_textured/{chunk}"
        ),
    output:
        mean_texture="results/{subject}/avatar_data/mean_texture.png",
        uv_mask="results/{subject}/avatar_data/uv_mask.png",
    log:
        "logs/{subject}/mean_texture.log",
    benchmark:
        "results/benchmarks/{subject}/mean_texture.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=measured_mem_mb("mean_texture"),
        runtime=measured_runtime("mean_texture"),
    script:
        "../scripts/mean_texture.py"
