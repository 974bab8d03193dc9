# Stage 10 (docs/lited.md): Lite-D fits, the Lite model fitted to each scan, per (subject, action, chunk).


rule lited:
    input:
        scan="results/{subject}/{action}/scan/{chunk}",
        body_fit="results/{subject}/{action}/body_fit",
        lite_model=lite_model_file(),
    output:
        lited=report(
            directory("results/{subject}/{action}/lited/{chunk}"),
            patterns=["{table,summary}.tsv"],
            caption="../report/lited.rst",
            category="10 Lite-D",
            subcategory="{subject}",
            labels={"subject": "{subject}", "action": "{action}", "chunk": "{chunk}"},
        ),
    log:
        "logs/{subject}/{action}/lited/{chunk}.log",
    benchmark:
        "results/benchmarks/{subject}/{action}/lited/{chunk}.tsv"
    group:
        "fit"
    conda:
        "../../envs/smplxlite.yaml"
    threads: 2
    resources:
        mem_mb=measured_mem_mb("lited"),
        runtime=measured_runtime("lited"),
    params:
        frames=chunk_frames,
        settings=lookup(within=config, dpath="lited"),
        seed=lookup(within=config, dpath="seed"),
    script:
        "../scripts/lited.py"
