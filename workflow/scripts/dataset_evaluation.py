from pathlib import Path

from smplxlite.evaluation import dataset_tables
from smplxlite.logs import log_to

with log_to(snakemake.log[0]):
    folders = dict(zip(map(tuple, snakemake.params.captures), snakemake.input.evaluations))
    dataset_tables(folders, Path(snakemake.output.markdown).parent)
