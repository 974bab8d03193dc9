# Stage 12 (docs/texture.md): the dataset evaluation, per (subject, action), then the tables of the whole run.


rule evaluation:
    input:
        capture=capture_dir,
        cameras=calibration_file,
        segmentation=action_chunks("results/{subject}/{action}/segmentation/{chunk}"),
        scan_textured=action_chunks("results/{subject}/{action}/scan_textured/{chunk}"),
        lited_textured=action_chunks(
            "results/{subject}/{action}/lited_textured/{chunk}"
        ),
    output:
        evaluation=report(
            directory("results/{subject}/{action}/evaluation"),
            patterns=["{figure,compare}.png"],
            caption="../report/evaluation.rst",
            category="12 Dataset evaluation",
            subcategory="{subject}",
            labels={
                "subject": "{subject}",
                "action": "{action}",
                "figure": "fits over the capture",
            },
        ),
    log:
        "logs/{subject}/{action}/evaluation.log",
    benchmark:
        "results/benchmarks/{subject}/{action}/evaluation.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=measured_mem_mb("evaluation"),
        runtime=measured_runtime("evaluation"),
    params:
        frames=action_frames,
        holdout_views=lookup(within=config, dpath="texture/holdout_views"),
    script:
        "../scripts/evaluation.py"


rule dataset_evaluation:
    input:
        evaluations=evaluated_actions(),
    output:
        subjects=report(
            "results/evaluation/subjects.tsv",
            caption="../report/dataset_evaluation.rst",
            category="12 Dataset evaluation",
            labels={"table": "per subject (Tab. I)"},
        ),
        actions=report(
            "results/evaluation/actions.tsv",
            caption="../report/dataset_evaluation.rst",
            category="12 Dataset evaluation",
            labels={"table": "per action"},
        ),
        frames="results/evaluation/frames.tsv",
        markdown="results/evaluation/dataset.md",
    log:
        "logs/evaluation/dataset.log",
    benchmark:
        "results/benchmarks/evaluation/dataset.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=measured_mem_mb("dataset_evaluation"),
        runtime=measured_runtime("dataset_evaluation"),
    params:
        captures=[list(key) for key in captures_with_calibration().index],
    script:
        "../scripts/dataset_evaluation.py"
