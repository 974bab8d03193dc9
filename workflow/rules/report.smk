# Stage 14 (docs/scaling.md, report): the run summary, after every other target: where the outputs are, and each
# rule's time, memory and bytes written from the jobs' benchmark files. `snakemake --report results/report.html`
# (`make report`) gathers it with the tables and pictures marked report() in the other rule files.


rule run_summary:
    input:
        outputs=summary_inputs(),
    output:
        summary="results/report/summary.txt",
        costs=report(
            "results/report/rule_costs.tsv",
            caption="../report/rule_costs.rst",
            category="14 Run",
            labels={"table": "time and memory per rule"},
        ),
        plot=report(
            "results/report/rule_costs.png",
            caption="../report/rule_costs.rst",
            category="14 Run",
            labels={"figure": "time and memory per rule"},
        ),
    log:
        "logs/run_summary.log",
    conda:
        "../../envs/smplxlite.yaml"
    params:
        rules_dir=os.path.relpath(RULES_DIR),
    script:
        "../scripts/run_summary.py"
