# Stage 13 (docs/avatar.md): the CVAE drivable avatar per subject: its dataset from the pipeline's own outputs, the
# poses of its rig, training, evaluation against the oracle and the naive avatar, the run's tables, every avatar driven
# by one sequence, and the supervision ablation of the appendix when avatar.ablation is set.


rule avatar_dataset:
    input:
        lited=subject_chunks("results/{subject}/{action}/lited/{chunk}"),
        lited_textured=subject_chunks(
            "results/{subject}/{action}/lited_textured/{chunk}"
        ),
        triangulation=subject_chunks("results/{subject}/{action}/triangulation/{chunk}"),
        body_fit=subject_actions("results/{subject}/{action}/body_fit"),
        mean_texture="results/{subject}/avatar_data/mean_texture.png",
        uv_mask="results/{subject}/avatar_data/uv_mask.png",
        lite_model=lite_model_file(),
    output:
        dataset="results/{subject}/avatar_data/dataset.npz",
    log:
        "logs/{subject}/avatar_dataset.log",
    benchmark:
        "results/benchmarks/{subject}/avatar_dataset.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=measured_mem_mb("avatar_dataset"),
        runtime=measured_runtime("avatar_dataset"),
    params:
        actions=avatar_actions,
        mean_texture_dir=subpath(input.mean_texture, parent=True),
        uv_size=lookup(within=config, dpath="avatar/uv_size"),
        alignment_rounds=lookup(within=config, dpath="avatar/texture_alignment"),
    script:
        "../scripts/avatar_dataset.py"


# the rig's fitted poses apart from training: they depend on the dataset and the rig's settings only, so a change of
# the losses, the epochs or the supervision (and the ablation's three trainings) does not fit them again
rule avatar_rig:
    input:
        dataset="results/{subject}/avatar_data/dataset.npz",
        lite_model=lite_model_file(),
    output:
        poses="results/{subject}/avatar_data/rig.npz",
    log:
        "logs/{subject}/avatar_rig.log",
    benchmark:
        "results/benchmarks/{subject}/avatar_rig.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    threads: 2
    resources:
        mem_mb=measured_mem_mb("avatar_rig"),
        runtime=measured_runtime("avatar_rig"),
    params:
        settings=avatar_rig_settings,
        device=lookup(within=config, dpath="device"),
    script:
        "../scripts/avatar_rig.py"


rule avatar:
    input:
        dataset="results/{subject}/avatar_data/dataset.npz",
        rig="results/{subject}/avatar_data/rig.npz",
        lite_model=lite_model_file(),
        cameras=subject_calibrations,
        segmentation=subject_chunks("results/{subject}/{action}/segmentation/{chunk}"),
    output:
        avatar=directory("results/{subject}/avatar"),
    log:
        "logs/{subject}/avatar.log",
    benchmark:
        "results/benchmarks/{subject}/avatar.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    threads: 2
    resources:
        mem_mb=measured_mem_mb("avatar"),
        runtime=measured_runtime("avatar"),
    params:
        actions=avatar_actions,
        settings=avatar_training_settings,
        seed=lookup(within=config, dpath="seed"),
        device=lookup(within=config, dpath="device"),
        holdout_views=lookup(within=config, dpath="texture/holdout_views"),
        supervision="",
        # outside the rule's output, which Snakemake removes before a rerun: an interrupted training resumes
        checkpoints="results/{subject}/avatar_checkpoints",
    script:
        "../scripts/avatar.py"


rule avatar_evaluation:
    input:
        dataset="results/{subject}/avatar_data/dataset.npz",
        avatar="results/{subject}/avatar",
        lite_model=lite_model_file(),
        cameras=subject_calibrations,
        segmentation=subject_chunks("results/{subject}/{action}/segmentation/{chunk}"),
        lited_textured=subject_chunks(
            "results/{subject}/{action}/lited_textured/{chunk}"
        ),
    output:
        evaluation=report(
            directory("results/{subject}/avatar_evaluation"),
            patterns=["{figure,compare}.png"],
            caption="../report/avatar_evaluation.rst",
            category="13 Avatar",
            subcategory="{subject}",
            labels={"subject": "{subject}", "figure": "captured vs rendered"},
        ),
    log:
        "logs/{subject}/avatar_evaluation.log",
    benchmark:
        "results/benchmarks/{subject}/avatar_evaluation.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    threads: 2
    resources:
        mem_mb=measured_mem_mb("avatar_evaluation"),
        runtime=measured_runtime("avatar_evaluation"),
    params:
        actions=avatar_actions,
        settings=avatar_training_settings,
        seed=lookup(within=config, dpath="seed"),
        device=lookup(within=config, dpath="device"),
        holdout_views=lookup(within=config, dpath="texture/holdout_views"),
    script:
        "../scripts/avatar_evaluation.py"


use rule avatar as avatar_ablation with:
    output:
        avatar=directory("results/{subject}/avatar_ablation/{supervision}/avatar"),
    log:
        "logs/{subject}/avatar_ablation/{supervision}.log",
    benchmark:
        "results/benchmarks/{subject}/avatar_ablation/{supervision}.tsv"
    resources:
        mem_mb=measured_mem_mb("avatar_ablation"),
        runtime=measured_runtime("avatar_ablation"),
    params:
        actions=avatar_actions,
        settings=avatar_training_settings,
        seed=lookup(within=config, dpath="seed"),
        device=lookup(within=config, dpath="device"),
        holdout_views=lookup(within=config, dpath="texture/holdout_views"),
        supervision="{supervision}",
        checkpoints="results/{subject}/avatar_ablation/{supervision}/checkpoints",


use rule avatar_evaluation as avatar_ablation_evaluation with:
    input:
        dataset="results/{subject}/avatar_data/dataset.npz",
        avatar="results/{subject}/avatar_ablation/{supervision}/avatar",
        lite_model=lite_model_file(),
        cameras=subject_calibrations,
        segmentation=subject_chunks("results/{subject}/{action}/segmentation/{chunk}"),
        lited_textured=subject_chunks(
            "results/{subject}/{action}/lited_textured/{chunk}"
        ),
    output:
        evaluation=directory(
            "results/{subject}/avatar_ablation/{supervision}/evaluation"
        ),
    log:
        "logs/{subject}/avatar_ablation/{supervision}_evaluation.log",
    benchmark:
        "results/benchmarks/{subject}/avatar_ablation/{supervision}_evaluation.tsv"
    resources:
        mem_mb=measured_mem_mb("avatar_ablation_evaluation"),
        runtime=measured_runtime("avatar_ablation_evaluation"),


rule avatar_tables:
    input:
        evaluations=expand(
            "results/{subject}/avatar_evaluation", subject=avatar_subjects()
        ),
        ablation=ablation_evaluations(),
    output:
        table=report(
            "results/evaluation/avatar.tsv",
            caption="../report/avatar_tables.rst",
            category="13 Avatar",
            labels={"table": "per subject, mode, cameras (Tab. II, III)"},
        ),
        markdown="results/evaluation/avatar.md",
    log:
        "logs/evaluation/avatar.log",
    benchmark:
        "results/benchmarks/evaluation/avatar.tsv"
    conda:
        "../../envs/smplxlite.yaml"
    resources:
        mem_mb=measured_mem_mb("avatar_tables"),
        runtime=measured_runtime("avatar_tables"),
    params:
        subjects=avatar_subjects(),
        ablation=ablation_keys(),
    script:
        "../scripts/avatar_tables.py"


DRIVE = drive_sequence()

# the driving of every avatar by one sequence, when a subject has an avatar
if DRIVE is not None:

    rule avatar_drive:
        input:
            driver=f"results/{DRIVE[0]}/avatar_data/dataset.npz",
            datasets=expand(
                "results/{subject}/avatar_data/dataset.npz", subject=avatar_subjects()
            ),
            avatars=expand("results/{subject}/avatar", subject=avatar_subjects()),
            cameras=drive_calibration(DRIVE),
            lite_model=lite_model_file(),
        output:
            drive=report(
                directory("results/avatar_drive"),
                patterns=["{name,contact_sheet}.png", "{name,drive}.gif"],
                caption="../report/avatar_drive.rst",
                category="13 Avatar",
                labels={"figure": "driven by one sequence", "file": "{name}"},
            ),
        log:
            "logs/avatar_drive.log",
        benchmark:
            "results/benchmarks/avatar_drive.tsv"
        conda:
            "../../envs/smplxlite.yaml"
        resources:
            mem_mb=measured_mem_mb("avatar_drive"),
            runtime=measured_runtime("avatar_drive"),
        params:
            subjects=avatar_subjects(),
            driver=DRIVE[0],
            action=DRIVE[1],
            capture=captures.loc[DRIVE].capture,
            camera=lookup(within=config, dpath="avatar/drive_camera"),
            settings=lookup(within=config, dpath="avatar"),
            seed=lookup(within=config, dpath="seed"),
            device=lookup(within=config, dpath="device"),
        script:
            "../scripts/avatar_drive.py"
