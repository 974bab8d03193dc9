"""The capture sheet (config/captures.tsv): one row per (subject, action) with its capture and calibration folders,
its inclusive frame range and its avatar split, read and checked before the workflow plans a job."""

from __future__ import annotations

import os
from pathlib import Path

import jsonschema
import pandas as pd
import yaml

from smplxlite.errors import SmplxliteError

CAPTURES_SCHEMA = Path(__file__).resolve().parents[1] / "schemas" / "captures.schema.yaml"
_SHOWN = 20


class CaptureSheetError(SmplxliteError):
    """The capture sheet is unreadable or a row is wrong; the message names the sheet, each row and the column."""


def read_captures(path: str | os.PathLike) -> pd.DataFrame:
    """The rows of a capture sheet, indexed by (subject, action) with those columns kept.

    Every value is a string except first_frame and last_frame (int). Lines starting with '#' are comments; an empty
    cell is an empty string. Raises CaptureSheetError naming the sheet and, for each wrong row (counted from 1 after
    the header), its subject/action and what is wrong: a column missing or not matching
    src/smplxlite/schemas/captures.schema.yaml, first_frame after last_frame, a (subject, action) given twice."""
    path = Path(path)
    if not path.is_file():
        raise CaptureSheetError(f"{path}: capture sheet not found")
    try:
        table = pd.read_csv(path, sep="\t", dtype=str, comment="#", keep_default_na=False).fillna("")
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as error:
        raise CaptureSheetError(f"{path}: not a tab-separated capture sheet: {error}") from error
    schema = yaml.safe_load(CAPTURES_SCHEMA.read_text())
    missing = [column for column in schema["required"] if column not in table.columns]
    if missing:
        raise CaptureSheetError(
            f"{path}: the header lacks the column(s) {', '.join(missing)}; expected {', '.join(schema['required'])}"
        )
    if table.empty:
        raise CaptureSheetError(f"{path}: no rows; a capture sheet lists one row per (subject, action)")
    validator = jsonschema.Draft202012Validator(schema)
    problems = []
    for number, row in enumerate(table.to_dict("records"), start=1):
        where = f"row {number} ({row.get('subject', '?')}/{row.get('action', '?')})"
        errors = list(validator.iter_errors(row))
        problems += [f"{where}: {'/'.join(map(str, error.absolute_path))}: {error.message}" for error in errors]
        if not errors and int(row["first_frame"]) > int(row["last_frame"]):
            problems.append(f"{where}: first_frame {row['first_frame']} is after last_frame {row['last_frame']}")
    if not problems:
        repeated = table[table.duplicated(["subject", "action"], keep=False)]
        for (subject, action), rows in repeated.groupby(["subject", "action"]).groups.items():
            numbers = ", ".join(str(index + 1) for index in rows)
            problems.append(f"rows {numbers} ({subject}/{action}): each (subject, action) must appear once")
    if problems:
        listed = "\n  ".join(problems[:_SHOWN])
        more = f"\n  ... and {len(problems) - _SHOWN} more" if len(problems) > _SHOWN else ""
        raise CaptureSheetError(f"{path}: {len(problems)} problem(s):\n  {listed}{more}")
    table = table.astype({"first_frame": int, "last_frame": int})
    return table.set_index(["subject", "action"], drop=False)
