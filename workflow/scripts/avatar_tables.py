from pathlib import Path

from smplxlite.avatar.tables import avatar_tables
from smplxlite.logs import log_to

with log_to(snakemake.log[0]):
    subjects = snakemake.params.subjects
    evaluations = dict(zip(subjects, snakemake.input.evaluations))
    ablation = {}
    for path, (subject, supervision) in zip(snakemake.input.ablation, snakemake.params.ablation):
        ablation.setdefault(subject, {})[supervision] = path
    avatar_tables(evaluations, Path(snakemake.output.table).parent, ablation)
