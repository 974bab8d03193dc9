# Stage 10 (docs/lited.md): Lite-D fits, the Lite model fitted to each scan, per (subject, action, chunk).


rule lited:
    input:
        scan="results/{subject}/{action}/scan/{chunk}",
        body_fit="results/{subject}/{action}/body_fit",
        lite_model=lite_model_file(),
    output:
        lited=directory("results/{subject}/{action}/lited/{chunk}"),
    log:
        "logs/{subject}/{action}/lited/{chunk}.log",
    benchmark:
        "results/benchmarks/{subject}/{action}/lited/{chunk}.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    threads: 2
    resources:
        mem_mb=6000,
    params:
        frames=chunk_frames,
        settings=lookup(within=config, dpath="lited"),
        seed=lookup(within=config, dpath="seed"),
    script:
        "../scripts/lited.py"
