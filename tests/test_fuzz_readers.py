"""Fuzzed readers: every reader of an outside format, fed mutations of a valid file, returns a well-formed value or
raises the project's own error (smplxlite.errors.SmplxliteError) with a message; never another exception, a hang or
a value that breaks its reader's contract (NaN coordinates, out-of-range ids, wrong shapes).

Two kinds of mutation, both drawn by hypothesis and derandomized so that CI tries the same examples every run:
bytes (truncate, overwrite, insert, delete, zero a span: what a bad disk or an interrupted copy does) and, for the
text formats, the parsed tree (a value replaced by another JSON value of any type, a key or item deleted, an item
repeated: what another tool's or a person's edit does). SMPLXLITE_FUZZ_EXAMPLES sets the examples per test (default
100); SMPLXLITE_FUZZ_COUNTS names a TSV file to which the examples tried per reader and how each ended are
written (the figures in docs/reliability.md)."""

from __future__ import annotations

import collections
import copy
import io
import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from datetime import timedelta
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from smplxlite.body.keypoints import NUM_KEYPOINTS
from smplxlite.body.model import load_body_model, save_body_model
from smplxlite.errors import SmplxliteError
from smplxlite.geometry import Camera
from smplxlite.io import (
    Board,
    Mesh,
    read_cameras_json,
    read_easymocap,
    read_floor,
    read_image,
    read_mesh,
    read_rig,
    write_cameras_json,
    write_easymocap,
    write_image,
    write_mesh,
)
from smplxlite.io.keypoints import (
    SmplParameters,
    read_annots,
    read_keypoints3d,
    read_openpose,
    read_smpl,
    write_annots,
    write_keypoints3d,
    write_openpose,
    write_smpl,
)
from smplxlite.testing import chain_body_model
from smplxlite.workflow.sheet import read_captures

EXAMPLES = int(os.environ.get("SMPLXLITE_FUZZ_EXAMPLES", "100"))
# a reader that takes 10 s on a file of a few kilobytes has hung in all but name
FUZZ = settings(
    max_examples=EXAMPLES,
    derandomize=True,
    database=None,
    deadline=timedelta(seconds=10),
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

RIG = {
    "name": "fuzz",
    "cameras": [
        {"name": "rgb00", "role": "rgb", "width": 40, "height": 30, "lens": "standard"},
        {"name": "ir00a", "role": "ir", "width": 40, "height": 30},
        {"name": "ir00b", "role": "ir", "width": 40, "height": 30},
    ],
    "stereo_pairs": [["ir00a", "ir00b"]],
    "board": {"squares_x": 5, "squares_y": 4, "square_length": 0.1, "marker_length": 0.07, "dictionary": "DICT_5X5"},
}
BOARD = Board(**RIG["board"])
FLOOR = {"view": 3}
CAPTURES = (
    "# a comment\n"
    "subject\taction\tcapture\tcalibration\tfirst_frame\tlast_frame\tsplit\n"
    "s01\tgreeting\tcaptures/s01/greeting\tcaptures/calibration\t0\t2\ttrain\n"
    "s01\twalking\tcaptures/s01/walking\tcaptures/calibration\t0\t5\ttest\n"
)


def _cameras() -> dict[str, Camera]:
    K = [[50.0, 0, 20], [0, 50.0, 15], [0, 0, 1]]
    turn = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])
    return {
        "rgb00": Camera(K=K, t=[0, 0, 2.0], dist=[0.01, 0, 0, 0, 0], width=40, height=30, role="rgb"),
        "ir00a": Camera(K=K, R=turn, t=[0.1, 0, 2.0], width=40, height=30, role="ir"),
    }


def _keypoints(columns: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    keypoints = np.c_[rng.uniform(1, 30, (NUM_KEYPOINTS, columns - 1)), rng.uniform(0.2, 1.0, NUM_KEYPOINTS)]
    keypoints[::7] = 0  # missing keypoints, as a detector leaves them
    return keypoints


def _mesh(textured: bool) -> Mesh:
    vertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]
    faces = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
    if not textured:
        return Mesh(vertices, faces, vertex_colors=np.full((4, 3), 0.5), vertex_normals=np.eye(4, 3) + 0.1)
    uvs = [[0, 0], [1, 0], [0, 1], [1, 1]]
    texture = np.random.default_rng(1).random((8, 8, 3)).astype(np.float32)
    return Mesh(vertices, faces, uvs=uvs, uv_faces=faces, texture=texture)


def _npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


@pytest.fixture(scope="module")
def samples(tmp_path_factory) -> dict[str, Path]:
    """Valid files of every outside format, written by the project's writers (or, for the hand-written formats, as
    a person writes them): {format: path}."""
    root = tmp_path_factory.mktemp("valid")
    (root / "rig.yaml").write_text(yaml.safe_dump(RIG, sort_keys=False))
    (root / "floor.yaml").write_text(yaml.safe_dump(FLOOR))
    (root / "captures.tsv").write_text(CAPTURES)
    write_easymocap(root / "intri.yml", root / "extri.yml", _cameras())
    write_cameras_json(root / "cameras.json", _cameras())
    write_annots(root / "annots.json", _keypoints(3, 0), 40, 30, "images/rgb00/000000.png")
    write_openpose(root / "openpose.json", _keypoints(3, 1))
    write_keypoints3d(root / "keypoints3d.json", _keypoints(4, 2))
    write_smpl(root / "smpl.json", SmplParameters(np.ones(3), np.zeros(3), np.zeros(12), np.zeros(4), np.zeros(2)))
    write_mesh(root / "scan.ply", _mesh(textured=False))
    write_mesh(root / "textured.obj", _mesh(textured=True))
    write_image(root / "depth.exr", np.random.default_rng(2).random((6, 5, 2)), channel_names=("Z", "A"))
    write_image(root / "view.png", np.random.default_rng(3).random((6, 5, 3)))
    save_body_model(root / "body.npz", chain_body_model(num_joints=3, vertices_per_bone=4))
    return {path.name: path for path in root.iterdir()}


# ---- mutations ----------------------------------------------------------------------------------------------------

JSON_VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**9), 10**9)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=6),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=6), children, max_size=3),
    max_leaves=8,
)


@st.composite
def mutated_bytes(draw, data: bytes) -> bytes:
    """`data` truncated, or with a span overwritten, inserted, deleted or zeroed."""
    kind = draw(st.sampled_from(("truncate", "overwrite", "insert", "delete", "zero")))
    start = draw(st.integers(0, len(data)))
    if kind == "truncate":
        return data[:start]
    if kind == "delete":
        return data[:start] + data[start + draw(st.integers(1, 64)) :]
    if kind == "zero":
        length = draw(st.integers(1, 64))
        return data[:start] + bytes(len(data[start : start + length])) + data[start + length :]
    chunk = draw(st.binary(min_size=1, max_size=16))
    end = start + len(chunk) if kind == "overwrite" else start
    return data[:start] + chunk + data[end:]


def _tree_paths(node, path=()):
    """Paths to the nodes of a parsed JSON/YAML tree; of a long list, only the first two and the last items'."""
    yield path
    if isinstance(node, dict):
        for key, child in node.items():
            yield from _tree_paths(child, (*path, key))
    elif isinstance(node, list):
        for index in sorted({0, 1, len(node) - 1} & set(range(len(node)))):
            yield from _tree_paths(node[index], (*path, index))


@st.composite
def mutated_tree(draw, tree):
    """`tree` with one to three edits: a node replaced by any JSON value, deleted, or (a list item) repeated."""
    tree = copy.deepcopy(tree)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(list(_tree_paths(tree))))
        if not path:
            tree = draw(JSON_VALUES)
            continue
        parent = tree
        for key in path[:-1]:
            parent = parent[key]
        kind = draw(st.sampled_from(("replace", "delete", "repeat")))
        if kind == "replace":
            parent[path[-1]] = draw(JSON_VALUES)
        elif kind == "delete":
            del parent[path[-1]]
        elif isinstance(parent, list):
            parent.insert(path[-1], copy.deepcopy(parent[path[-1]]))
    return tree


# ---- what a reader may return -------------------------------------------------------------------------------------


def _check_cameras(cameras: dict[str, Camera]) -> None:
    assert cameras
    for camera in cameras.values():
        assert camera.K.shape == (3, 3) and camera.R.shape == (3, 3) and camera.t.shape == (3,)
        for array in (camera.K, camera.R, camera.t, camera.dist):
            assert np.all(np.isfinite(array))
        assert camera.width > 0 and camera.height > 0 and camera.role in ("rgb", "ir")
        assert np.allclose(camera.R @ camera.R.T, np.eye(3), atol=1e-5)


def _check_keypoints(columns: int) -> Callable[[np.ndarray], None]:
    def check(keypoints: np.ndarray) -> None:
        assert keypoints.shape == (NUM_KEYPOINTS, columns)
        assert np.all(np.isfinite(keypoints))
        assert np.all(keypoints[:, -1] >= 0)
        assert np.all(keypoints[keypoints[:, -1] == 0, :-1] == 0)  # a missing keypoint has zero coordinates

    return check


def _check_smpl(parameters: SmplParameters) -> None:
    assert parameters.Rh.shape == (3,) and parameters.Th.shape == (3,) and len(parameters.poses) % 3 == 0
    for key in ("Rh", "Th", "poses", "shapes", "expression"):
        assert np.all(np.isfinite(getattr(parameters, key)))


def _check_mesh(mesh: Mesh) -> None:
    assert len(mesh.vertices) and np.all(np.isfinite(mesh.vertices))
    assert len(mesh.faces) == 0 or (mesh.faces.min() >= 0 and mesh.faces.max() < len(mesh.vertices))
    if mesh.uv_faces is not None:
        assert np.all(np.isfinite(mesh.uvs)) and mesh.uv_faces.shape == mesh.faces.shape
        assert len(mesh.uv_faces) == 0 or (mesh.uv_faces.min() >= 0 and mesh.uv_faces.max() < len(mesh.uvs))


def _check_image(image: np.ndarray) -> None:
    assert image.ndim == 3 and image.dtype == np.float32 and image.shape[0] > 0 and image.shape[1] > 0


def _check_png(image: np.ndarray) -> None:
    _check_image(image)
    assert image.min() >= 0 and image.max() <= 1


def _check_rig(rig) -> None:
    assert rig.cameras
    for left, right in rig.stereo_pairs:
        assert rig.cameras[left].role == rig.cameras[right].role == "ir"


def _check_captures(table) -> None:
    assert {"subject", "action", "capture", "calibration", "split"} <= set(table.columns)
    assert (table.first_frame <= table.last_frame).all() and not table.index.duplicated().any()


def _check_body_model(model) -> None:
    model.validate("fuzzed body model")


@dataclass(frozen=True)
class Reader:
    """One reader under the fuzzer: the sample it reads, how it is called on a path, what it may return, and how the
    file is parsed into a tree for tree mutations (None: bytes only)."""

    sample: str
    read: Callable[[Path], object]
    check: Callable[[object], None]
    tree: str | None = None


def _read_easymocap_intri(path: Path):
    return read_easymocap(path, path.with_name("extri.yml"))


def _read_easymocap_extri(path: Path):
    return read_easymocap(path.with_name("intri.yml"), path)


READERS = {
    "rig.yaml": Reader("rig.yaml", read_rig, _check_rig, tree="yaml"),
    "floor.yaml": Reader("floor.yaml", lambda path: read_floor(path, BOARD), lambda floor: None, tree="yaml"),
    "captures.tsv": Reader("captures.tsv", read_captures, _check_captures),
    "intri.yml": Reader("intri.yml", _read_easymocap_intri, _check_cameras),
    "extri.yml": Reader("extri.yml", _read_easymocap_extri, _check_cameras),
    "cameras.json": Reader("cameras.json", read_cameras_json, _check_cameras, tree="json"),
    "annots": Reader("annots.json", read_annots, _check_keypoints(3), tree="json"),
    "openpose": Reader("openpose.json", read_openpose, _check_keypoints(3), tree="json"),
    "keypoints3d": Reader("keypoints3d.json", read_keypoints3d, _check_keypoints(4), tree="json"),
    "smpl": Reader("smpl.json", read_smpl, _check_smpl, tree="json"),
    "ply": Reader("scan.ply", read_mesh, _check_mesh),
    "obj": Reader("textured.obj", read_mesh, _check_mesh),
    "exr": Reader("depth.exr", read_image, _check_image),
    "png": Reader("view.png", read_image, _check_png),
    "body model npz": Reader("body.npz", load_body_model, _check_body_model),
}


@pytest.fixture(scope="module")
def scratch(samples, tmp_path_factory) -> Path:
    """A folder with copies of every sample, where each example's mutated file is written (hypothesis runs a test
    body many times within one test, so a folder per example would cost more than the read)."""
    folder = tmp_path_factory.mktemp("fuzzed")
    for name, path in samples.items():
        (folder / name).write_bytes(path.read_bytes())
    return folder


# (reader's sample, 'value' or 'error') -> examples
COUNTS: collections.Counter = collections.Counter()


@pytest.fixture(scope="module", autouse=True)
def fuzz_counts():
    """Write COUNTS to SMPLXLITE_FUZZ_COUNTS, where set, once the module's tests have run."""
    yield
    if os.environ.get("SMPLXLITE_FUZZ_COUNTS"):
        rows = ["reader\tsample\texamples\tvalues\terrors"]
        for name, reader in READERS.items():
            values, errors = COUNTS[reader.sample, "value"], COUNTS[reader.sample, "error"]
            rows.append(f"{name}\t{reader.sample}\t{values + errors}\t{values}\t{errors}")
        Path(os.environ["SMPLXLITE_FUZZ_COUNTS"]).write_text("\n".join(rows) + "\n")


def _read_mutated(reader: Reader, scratch: Path, data: bytes) -> None:
    """Write `data` in place of the reader's sample (beside the files it reads with it) and read it: a value must
    pass the reader's check, an error must be a SmplxliteError with a message."""
    path = scratch / reader.sample
    original = path.read_bytes()
    path.write_bytes(data)
    try:
        value = reader.read(path)
    except SmplxliteError as error:
        assert str(error).strip()
        COUNTS[reader.sample, "error"] += 1
    else:
        reader.check(value)
        COUNTS[reader.sample, "value"] += 1
    finally:
        path.write_bytes(original)


@pytest.mark.parametrize("name", READERS)
def test_valid_sample_reads(name, samples):
    """The unmutated sample reads and passes its check: the fuzzer starts from a file the reader accepts."""
    reader = READERS[name]
    reader.check(reader.read(samples[reader.sample]))


@pytest.mark.parametrize("name", READERS)
def test_mutated_bytes(name, samples, scratch):
    reader = READERS[name]

    @FUZZ
    @given(data=mutated_bytes(samples[reader.sample].read_bytes()))
    def run(data):
        _read_mutated(reader, scratch, data)

    run()


TREE_READERS = [name for name, reader in READERS.items() if reader.tree]


@pytest.mark.parametrize("name", TREE_READERS)
def test_mutated_tree(name, samples, scratch):
    reader = READERS[name]
    text = samples[reader.sample].read_text()
    tree = yaml.safe_load(text) if reader.tree == "yaml" else json.loads(text)

    @FUZZ
    @given(mutated=mutated_tree(tree))
    def run(mutated):
        if reader.tree == "yaml":
            data = yaml.safe_dump(mutated, allow_unicode=True).encode()
        else:
            data = json.dumps(mutated).encode()
        _read_mutated(reader, scratch, data)

    run()


@st.composite
def mutated_sheet(draw) -> str:
    """The capture sheet with one to three cells replaced by arbitrary text (tabs and newlines included) or rows
    repeated or dropped."""
    rows = [line.split("\t") for line in CAPTURES.splitlines()[1:]]
    for _ in range(draw(st.integers(1, 3))):
        row = draw(st.integers(0, len(rows) - 1))
        kind = draw(st.sampled_from(("cell", "repeat", "drop")))
        if kind == "cell" and rows[row]:
            column = draw(st.integers(0, len(rows[row]) - 1))
            rows[row][column] = draw(st.text(alphabet=st.characters(codec="utf-8"), max_size=8))
        elif kind == "repeat":
            rows.insert(row, list(rows[row]))
        elif len(rows) > 1:
            del rows[row]
    return "\n".join("\t".join(row) for row in rows) + "\n"


def test_mutated_capture_sheet(samples, scratch):
    reader = READERS["captures.tsv"]

    @FUZZ
    @given(text=mutated_sheet())
    def run(text):
        _read_mutated(reader, scratch, text.encode())

    run()


@st.composite
def mutated_npz(draw, arrays: dict[str, np.ndarray]) -> bytes:
    """A body model file with one array dropped, or replaced by an array of another shape or type."""
    arrays = dict(arrays)
    key = draw(st.sampled_from(sorted(arrays)))
    kind = draw(st.sampled_from(("drop", "reshape", "retype", "poison")))
    if kind == "drop":
        del arrays[key]
    elif kind == "reshape":
        arrays[key] = arrays[key].reshape(-1)[: draw(st.integers(0, max(0, arrays[key].size - 1)))]
    elif kind == "retype":
        dtype = draw(st.sampled_from((np.int8, np.float16, np.bool_, "U3")))
        try:
            arrays[key] = arrays[key].astype(dtype)
        except ValueError:  # names that are not numbers: zeros of the new type in their place
            arrays[key] = np.zeros(arrays[key].shape, dtype=dtype)
    elif arrays[key].dtype.kind == "f" and arrays[key].size:
        poisoned = arrays[key].copy()
        poisoned.reshape(-1)[draw(st.integers(0, poisoned.size - 1))] = draw(st.sampled_from((np.nan, np.inf, 1e30)))
        arrays[key] = poisoned
    return _npz_bytes(arrays)


def test_mutated_body_model_arrays(samples, scratch):
    reader = READERS["body model npz"]
    with np.load(samples[reader.sample]) as data:
        arrays = {key: data[key] for key in data.files}

    @FUZZ
    @given(data=mutated_npz(arrays))
    def run(data):
        _read_mutated(reader, scratch, data)

    run()
