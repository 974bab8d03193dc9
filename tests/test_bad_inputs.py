"""The bad-input matrix (docs/reliability.md): one fault per row, put into a copy of the tiny run and run through
Snakemake with --keep-going. Each row asserts that the run fails with a message naming the file, camera, row or key
(or, where the stage says so, reads the bad value as missing and warns); that the faulted outputs are not written and
no temporary file is left in results/; that the outputs the fault does not touch are produced; and that once the
fault is mended, the same targets come out as in the unfaulted run."""

from __future__ import annotations

import contextlib
import json
import shutil
import subprocess
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from smplxlite.io import Mesh, read_mesh, write_image, write_mesh
from tests.workflow_runs import assert_same_output, remove_output, snakemake, temporary_files

pytestmark = pytest.mark.slow

CAPTURE = "resources/captures/tiny/s01/greeting"
SESSION = "resources/captures/tiny/calibration"
CALIBRATION = "results/calibration/tiny_calibration/cameras.json"
SHEET = "config/tiny/captures.tsv"
ANNOTS = f"{CAPTURE}/annots/rgb00/000001.json"
SCAN = "results/s01/greeting/scan/000000/000001.ply"
BODY_MODEL = "resources/body_models/anny/model.npz"
IMPORT = ("--config", "calibration={method: import}")


def both(pattern: str) -> tuple[str, str]:
    """`pattern` ({action}) for the faulted action (greeting) and the untouched one (walking)."""
    return pattern.format(action="greeting"), pattern.format(action="walking")


CAPTURE_CHECKS = both("results/s01/{action}/capture_check/000000.json")
KEYPOINTS = both("results/s01/{action}/keypoints2d/000000")
STEREO = both("results/s01/{action}/stereo/000000")
LITED = both("results/s01/{action}/lited/000000")
LITE = ("resources/body_models/anny_lite/model.npz",)


@dataclass(frozen=True)
class Fault:
    """One row of the matrix.

    inject: puts the fault into the working copy; touched: the paths it changes, restored from the unfaulted run to
    mend it (a path the unfaulted run lacks is removed); mend: mends it otherwise (an imported calibration is
    mended by a good file, not by none); targets: the files the run asks for (deleted first, so that the run must
    make them); failed: those the fault must keep from being written (the rest must be written); messages: text
    that Snakemake's output or the jobs' logs must hold; args: more arguments of both runs; fault_args: of the
    faulted run only; stale: outputs the faulted run made from the bad input, deleted by the mend (Snakemake does not
    look for a changed file inside a folder it made); mount: a tmpfs
    (folder, mount options) over a results folder during the faulted run; outcome: the docs' words."""

    name: str
    inject: Callable[[Path], None]
    targets: tuple[str, ...]
    failed: tuple[str, ...]
    messages: tuple[str, ...]
    outcome: str
    touched: tuple[str, ...] = ()
    mend: Callable[[Path, Path], None] | None = None
    args: tuple[str, ...] = ()
    mount: tuple[str, str] | None = None
    fault_args: tuple[str, ...] = ()
    stale: tuple[str, ...] = ()


def truncate(relative: str) -> Callable[[Path], None]:
    def inject(work: Path) -> None:
        path = work / relative
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])

    return inject


def write_bytes(relative: str, data: bytes) -> Callable[[Path], None]:
    return lambda work: (work / relative).write_bytes(data)


def delete(relative: str) -> Callable[[Path], None]:
    return lambda work: (work / relative).unlink()


def wrong_size_image(work: Path) -> None:
    write_image(work / CAPTURE / "rgb/rgb02/000000.png", np.full((150, 200, 3), 0.5))


def extra_camera(work: Path) -> None:
    shutil.copytree(work / CAPTURE / "rgb/rgb00", work / CAPTURE / "rgb/rgb09")


def imported_calibration(change: Callable[[dict], None] | None) -> Callable[[Path], None]:
    """A cameras.json in the calibration session (calibration.method import): the calibration of the run in
    `source` (default: the working copy itself), with `change` applied (None: as it is, which mends the faulted
    rows)."""

    def inject(work: Path, source: Path | None = None) -> None:
        cameras = json.loads(((source or work) / CALIBRATION).read_text())
        if change is not None:
            change(cameras)
        (work / SESSION / "cameras.json").write_text(json.dumps(cameras))

    return inject


def nan_focal_length(cameras: dict) -> None:
    cameras["rgb01"]["K"][0][0] = float("nan")


def singular_intrinsics(cameras: dict) -> None:
    cameras["ir00a"]["K"][2] = [0.0, 0.0, 0.0]


def another_rigs_names(cameras: dict) -> None:
    for name in list(cameras):
        cameras[f"cam_{name}"] = cameras.pop(name)


def sheet_edit(edit: Callable[[list[str]], list[str]]) -> Callable[[Path], None]:
    def inject(work: Path) -> None:
        lines = (work / SHEET).read_text().splitlines()
        (work / SHEET).write_text("\n".join(edit(lines)) + "\n")

    return inject


def duplicate_first_row(lines: list[str]) -> list[str]:
    return [*lines, lines[1]]


def walking_backwards(lines: list[str]) -> list[str]:
    fields = lines[2].split("\t")
    fields[4], fields[5] = "2", "0"
    return [lines[0], lines[1], "\t".join(fields)]


def annots_edit(edit: Callable[[dict], None]) -> Callable[[Path], None]:
    def inject(work: Path) -> None:
        data = json.loads((work / ANNOTS).read_text())
        edit(data)
        (work / ANNOTS).write_text(json.dumps(data))

    return inject


def nan_keypoint(data: dict) -> None:
    data["annots"][0]["keypoints"][4][0] = float("nan")


def dropped_body_keypoint(data: dict) -> None:
    data["annots"][0]["keypoints"].pop()


def empty_scan(work: Path) -> None:
    (work / SCAN).write_bytes(
        b"ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty double x\nproperty double y\n"
        b"property double z\nelement face 0\nproperty list uchar uint vertex_indices\nend_header\n"
    )


def non_manifold_scan(work: Path) -> None:
    """The scan with a fin (a third face on one of its edges, 5 cm out) and a face repeated: non-manifold edges."""
    mesh = read_mesh(work / SCAN)
    a, b, c = mesh.faces[0]
    fin_tip = (mesh.vertices[a] + mesh.vertices[b]) / 2 + [0.0, 0.0, 0.05]
    write_mesh(
        work / SCAN,
        Mesh(
            np.vstack([mesh.vertices, fin_tip]),
            np.vstack([mesh.faces, [[a, b, len(mesh.vertices)], [a, b, c]]]),
            vertex_normals=None if mesh.vertex_normals is None else np.vstack([mesh.vertex_normals, [0.0, 0.0, 1.0]]),
        ),
    )


def body_model_without_weights(work: Path) -> None:
    with np.load(work / BODY_MODEL) as data:
        arrays = {key: data[key] for key in data.files if key != "weights"}
    with (work / BODY_MODEL).open("wb") as handle:
        np.savez(handle, **arrays)


FAULTS = [
    Fault(
        "truncated PNG",
        truncate(f"{CAPTURE}/rgb/rgb01/000001.png"),
        CAPTURE_CHECKS,
        CAPTURE_CHECKS[:1],
        ("rgb01/000001.png", "truncated PNG"),
        "capture_check fails for the chunk",
        touched=(f"{CAPTURE}/rgb/rgb01/000001.png",),
    ),
    Fault(
        "zero-byte image",
        write_bytes(f"{CAPTURE}/ir/ir00b/000002.png", b""),
        CAPTURE_CHECKS,
        CAPTURE_CHECKS[:1],
        ("ir00b/000002.png", "not a PNG file"),
        "capture_check fails for the chunk",
        touched=(f"{CAPTURE}/ir/ir00b/000002.png",),
    ),
    Fault(
        "image of the wrong size",
        wrong_size_image,
        CAPTURE_CHECKS,
        CAPTURE_CHECKS[:1],
        ("camera 'rgb02' frame 0", "200x150, rig.yaml says 400x300"),
        "capture_check fails for the chunk",
        touched=(f"{CAPTURE}/rgb/rgb02/000000.png",),
    ),
    Fault(
        "camera folder missing a frame",
        delete(f"{CAPTURE}/rgb/rgb03/000002.png"),
        CAPTURE_CHECKS,
        CAPTURE_CHECKS[:1],
        ("camera 'rgb03' frame 2 is missing",),
        "capture_check fails for the chunk",
        touched=(f"{CAPTURE}/rgb/rgb03/000002.png",),
    ),
    Fault(
        "extra camera not in rig.yaml",
        extra_camera,
        CAPTURE_CHECKS,
        CAPTURE_CHECKS[:1],
        ("camera 'rgb09' is not declared in rig.yaml",),
        "capture_check fails for the chunk",
        touched=(f"{CAPTURE}/rgb/rgb09",),
    ),
    Fault(
        "missing background plate",
        delete(f"{CAPTURE}/background/ir/ir01a.png"),
        CAPTURE_CHECKS,
        CAPTURE_CHECKS[:1],
        ("background plate of camera 'ir01a' is missing",),
        "capture_check fails for the chunk",
        touched=(f"{CAPTURE}/background/ir/ir01a.png",),
    ),
    Fault(
        "calibration with a NaN",
        imported_calibration(nan_focal_length),
        (CALIBRATION,),
        (CALIBRATION,),
        ("cameras.json: camera 'rgb01'", "K must be finite"),
        "calibration fails for the session",
        mend=imported_calibration(None),
        args=IMPORT,
    ),
    Fault(
        "calibration with a singular matrix",
        imported_calibration(singular_intrinsics),
        (CALIBRATION,),
        (CALIBRATION,),
        ("cameras.json: camera 'ir00a'", "K must be a pinhole matrix"),
        "calibration fails for the session",
        mend=imported_calibration(None),
        args=IMPORT,
    ),
    Fault(
        "calibration of another rig",
        imported_calibration(another_rigs_names),
        (CALIBRATION,),
        (CALIBRATION,),
        ("no calibration for camera(s) rgb00, rgb01", "calibration of another rig"),
        "calibration fails for the session",
        mend=imported_calibration(None),
        args=IMPORT,
    ),
    Fault(
        "duplicate rows in captures.tsv",
        sheet_edit(duplicate_first_row),
        CAPTURE_CHECKS,
        CAPTURE_CHECKS,
        ("captures.tsv", "rows 1, 3 (s01/greeting): each (subject, action) must appear once"),
        "the run stops before any job, naming the rows",
        touched=(SHEET,),
    ),
    Fault(
        "first_frame after last_frame",
        sheet_edit(walking_backwards),
        CAPTURE_CHECKS,
        CAPTURE_CHECKS,
        ("captures.tsv", "row 2 (s01/walking): first_frame 2 is after last_frame 0"),
        "the run stops before any job, naming the row",
        touched=(SHEET,),
    ),
    Fault(
        "annots with a NaN",
        annots_edit(nan_keypoint),
        KEYPOINTS,
        (),
        ("rgb00/000001.json: 1 keypoint(s) with NaN, infinite or negative values set to missing",),
        "the keypoint is read as missing, with a warning naming the file",
        touched=(ANNOTS,),
        stale=KEYPOINTS[:1],
    ),
    Fault(
        "annots with a wrong keypoint count",
        annots_edit(dropped_body_keypoint),
        KEYPOINTS,
        KEYPOINTS[:1],
        ("rgb00/000001.json", "24"),
        "keypoints2d fails for the chunk",
        touched=(ANNOTS,),
    ),
    Fault(
        "annots that are not JSON",
        write_bytes(ANNOTS, b'{"annots": [{"personID": 0, "keypoints": [[1, 2'),
        KEYPOINTS,
        KEYPOINTS[:1],
        ("rgb00/000001.json: not valid JSON",),
        "keypoints2d fails for the chunk",
        touched=(ANNOTS,),
    ),
    Fault(
        "empty scan PLY",
        empty_scan,
        LITED[:1],
        LITED[:1],
        ("000001.ply: no vertices",),
        "lited fails for the chunk",
        touched=(SCAN,),
    ),
    Fault(
        "non-manifold scan PLY",
        non_manifold_scan,
        LITED[:1],
        (),
        ("frame 1 (2 of 3): chamfer",),
        "lited fits it as any scan: it matches closest points on the faces, whatever their edges",
        touched=(SCAN,),
        stale=LITED[:1],
    ),
    Fault(
        "body model without a key",
        body_model_without_weights,
        LITE,
        LITE,
        ("model.npz: missing keys weights",),
        "every job that loads the model fails, naming the file and the key",
        touched=(BODY_MODEL,),
    ),
    Fault(
        "config key misspelt",
        lambda work: None,
        CAPTURE_CHECKS,
        CAPTURE_CHECKS,
        ("triangulaton",),
        "the run stops before any job, naming the key",
        fault_args=("--config", "triangulaton={min_inliers: 2}"),
    ),
    Fault(
        "config value of the wrong type",
        lambda work: None,
        CAPTURE_CHECKS,
        CAPTURE_CHECKS,
        ("frames_per_job", "'three' is not of type 'integer'"),
        "the run stops before any job, naming the key",
        fault_args=("--config", "frames_per_job=three"),
    ),
    Fault(
        "read-only results folder",
        lambda work: None,
        CAPTURE_CHECKS,
        CAPTURE_CHECKS,
        ("results: the run cannot write there (Read-only file system)",),
        "the run stops before any job, naming the folder",
        mount=("results", "ro,size=1m"),
    ),
    Fault(
        "full disk",
        lambda work: None,
        STEREO,
        STEREO[:1],
        ("no space left on the device", "results/s01/greeting/stereo"),
        "the chunk's job fails, naming the file; no partial file is left",
        mount=("results/s01/greeting/stereo", "size=16k"),
    ),
]


@pytest.mark.parametrize("fault", FAULTS, ids=[fault.name for fault in FAULTS])
def test_bad_input(fault, tiny_run, tmp_path):
    work = tmp_path / "run"
    shutil.copytree(tiny_run, work, symlinks=True)
    fault.inject(work)
    for target in fault.targets:
        remove_output(work / target)
    started = time.time()
    configfile = "--configfile=config/tiny/config.yaml"
    # targets before --config, which takes every word after it
    faulted_run = (configfile, "--keep-going", *fault.targets, *fault.args, *fault.fault_args)
    with _tmpfs(work, fault.mount):
        result = snakemake(work, *faulted_run, check=False)
    logs = [path.read_text() for path in (work / "logs").rglob("*.log") if path.stat().st_mtime >= started]
    said = "\n".join([result.stdout, result.stderr, *logs])
    assert result.returncode != 0 or not fault.failed, f"{fault.name}: the run did not fail"
    for message in fault.messages:
        assert message in said, f"{fault.name}: {message!r} not in what the run said:\n{said[-8000:]}"
    for target in fault.targets:
        assert (work / target).exists() == (target not in fault.failed), f"{fault.name}: {target}"
    assert not temporary_files(work / "results"), f"{fault.name}: half-written files left"

    if fault.mend is not None:
        fault.mend(work, tiny_run)
    for relative in fault.touched:
        _restore(tiny_run / relative, work / relative)
    for stale in fault.stale:
        remove_output(work / stale)
    snakemake(work, configfile, *fault.targets, *fault.args)
    for target in fault.targets:
        assert_same_output(tiny_run / target, work / target)


def _restore(source: Path, path: Path) -> None:
    """`path` made as `source`, as a person mends a file: written anew, so that its time says it changed; removed
    where `source` is absent."""
    remove_output(path)
    if source.is_dir():
        shutil.copytree(source, path, copy_function=shutil.copy)
    elif source.exists():
        shutil.copy(source, path)


@contextlib.contextmanager
def _tmpfs(work: Path, mount: tuple[str, str] | None) -> Iterator[None]:
    """A tmpfs with `options` over the results folder `mount[0]` during the block (a full or read-only disk)."""
    if mount is None:
        yield
        return
    folder, options = work / mount[0], mount[1].split(",")
    folder.mkdir(parents=True, exist_ok=True)
    writable = ",".join(option for option in options if option != "ro")
    attempt = subprocess.run(["mount", "-t", "tmpfs", "-o", writable, "tmpfs", str(folder)], capture_output=True)
    if attempt.returncode != 0:
        pytest.skip(f"this machine does not let the tests mount a tmpfs ({attempt.stderr.decode().strip()})")
    try:
        # a file in it, so that Snakemake's clean-up of empty output folders leaves the mount point alone
        (folder / "mount-point").touch()
        if "ro" in options:
            subprocess.run(["mount", "-o", "remount,ro", str(folder)], check=True)
        yield
    finally:
        subprocess.run(["umount", str(folder)], check=True)
