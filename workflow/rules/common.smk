# Sheet loading, config validation, wildcard constraints and input functions shared by every rule file.
from pathlib import Path

import pandas as pd
from snakemake.utils import validate

from smplxlite.workflow import frame_chunks

validate(config, schema="../schemas/config.schema.yaml")

captures = pd.read_csv(config["captures"], sep="\t", dtype=str, comment="#").fillna("")
validate(captures, schema="../schemas/captures.schema.yaml")
captures = captures.astype({"first_frame": int, "last_frame": int})
if captures.duplicated(["subject", "action"]).any():
    raise ValueError(f"{config['captures']}: each (subject, action) must appear once")
captures = captures.set_index(["subject", "action"], drop=False)


def _chunks_of(key, row):
    try:
        return frame_chunks(row.first_frame, row.last_frame, config["frames_per_job"])
    except ValueError as error:
        raise ValueError(f"{config['captures']}: {key[0]}/{key[1]}: {error}") from error


CHUNKS = {key: _chunks_of(key, row) for key, row in captures.iterrows()}


wildcard_constraints:
    subject="[A-Za-z0-9_-]+",
    action="[A-Za-z0-9_-]+",
    chunk=r"\d{6}",


def capture_row(wildcards):
    return captures.loc[(wildcards.subject, wildcards.action)]


def capture_dir(wildcards):
    return capture_row(wildcards).capture


def capture_rig(wildcards):
    return Path(capture_dir(wildcards), "rig.yaml")


def smplx_source_file(wildcards):
    path = config["body_model"]["smplx"]["path"]
    if not path:
        raise ValueError(
            "the SMPL-X body model was requested but body_model.smplx.path is not set: "
            "point it at your SMPLX_NEUTRAL.npz (see config/README.md)"
        )
    return path


def chunk_frames(wildcards):
    """Frames of the {chunk} of a (subject, action)."""
    return CHUNKS[(wildcards.subject, wildcards.action)][wildcards.chunk]


def body_model_file(name=None):
    """The converted body model that the stages use (config body_model.name)."""
    return f"resources/body_models/{name or config['body_model']['name']}/model.npz"


def captures_on_disk():
    """Rows whose capture folder holds a rig.yaml. Other rows are reported, not silently dropped: their
    stages join the run once the capture exists."""
    present = captures[[Path(path, "rig.yaml").is_file() for path in captures.capture]]
    for key in captures.index.difference(present.index):
        logger.warning(
            f"capture {key[0]}/{key[1]}: {captures.loc[key].capture}/rig.yaml not found; "
            "its stages are left out of this run"
        )
    return present


def per_chunk(pattern, rows=None):
    """Expand `pattern` over (subject, action, chunk) of the given capture rows (default: all)."""
    rows = captures if rows is None else rows
    return [
        pattern.format(subject=subject, action=action, chunk=chunk)
        for subject, action in rows.index
        for chunk in CHUNKS[(subject, action)]
    ]


def all_targets():
    return [
        body_model_file(),
        *per_chunk(
            "results/{subject}/{action}/capture_check/{chunk}.json", captures_on_disk()
        ),
    ]
