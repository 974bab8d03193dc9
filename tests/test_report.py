"""The HTML report of the tiny run (`snakemake --report`), opened in Debian's headless chromium."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from tests.workflow_runs import snakemake

# Flags of a headless chromium on a machine without a display or network: no sandbox as root, no GPU, no
# background connections (each would be refused), a fresh profile
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
)


def chromium(*args: str, profile) -> subprocess.CompletedProcess:
    program = shutil.which("chromium")
    assert program, "chromium not found: run .ci/sysdeps.sh --test (installs Debian's chromium)"
    return subprocess.run(
        [program, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *args],
        capture_output=True,
        text=True,
        timeout=180,
    )


@pytest.mark.slow
def test_the_report_holds_the_tables_and_pictures_by_stage_and_opens_in_a_browser(tiny_run, tmp_path):
    report = tmp_path / "report.html"
    snakemake(tiny_run, f"--report={report}", "--configfile=config/tiny/config.yaml")
    html = report.read_text()
    for category in ("00 Capture", "08 Body fit", "10 Lite-D", "12 Dataset evaluation", "13 Avatar", "14 Run"):
        assert category in html, category
    for result in ("subjects.tsv", "compare.png", "contact_sheet.png", "drive.gif", "rule_costs.png"):
        assert result in html, result

    # the report is a page that builds itself with JavaScript: its categories must be in the DOM it renders
    dom = chromium("--virtual-time-budget=20000", "--dump-dom", f"file://{report}", profile=tmp_path / "profile")
    assert dom.returncode == 0, dom.stderr[-3000:]
    for category in ("Capture", "Body fit", "Lite-D", "Dataset evaluation", "Avatar", "Run"):
        assert category in dom.stdout, (category, dom.stdout[:3000])

    screenshot = tmp_path / "report.png"
    shot = chromium(
        "--virtual-time-budget=20000",
        "--window-size=1400,900",
        f"--screenshot={screenshot}",
        f"file://{report}",
        profile=tmp_path / "profile",
    )
    assert shot.returncode == 0 and screenshot.is_file(), shot.stderr[-3000:]
    pixels = np.asarray(Image.open(screenshot).convert("L"), dtype=float)
    assert pixels.shape == (900, 1400) and pixels.std() > 10  # a page was drawn, not a blank window

    costs = pd.read_csv(tiny_run / "results" / "report" / "rule_costs.tsv", sep="\t")
    assert {"scan", "lited", "avatar"} <= set(costs.rule) and (costs.seconds > 0).all()
    summary = (tiny_run / "results" / "report" / "summary.txt").read_text()
    assert "avatar" in summary and "rule_costs.png" in summary
