from pathlib import Path

from smplxlite.io.atomic import atomic_path, write_text_atomic
from smplxlite.logs import log_to
from smplxlite.workflow.summary import summarise
from smplxlite.workflow.timing import plot_rule_costs, rule_costs

with log_to(snakemake.log[0]):
    costs = rule_costs(".", Path(snakemake.params.rules_dir))
    with atomic_path(snakemake.output.costs) as temporary:
        costs.to_csv(temporary, sep="\t", index=False, float_format="%.2f")
    plot_rule_costs(costs, snakemake.output.plot)
    write_text_atomic(snakemake.output.summary, "\n".join(summarise(Path("."))) + "\n")
