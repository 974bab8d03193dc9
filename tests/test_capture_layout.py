"""The capture layout reader and validator name the file and what is wrong."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from smplxlite.io import CaptureError, read_capture, read_rig, validate_capture, write_image
from smplxlite.io.capture import check_capture_to_file

RIG = {
    "name": "test",
    "cameras": [
        {"name": "rgb_00", "role": "rgb", "width": 32, "height": 24},
        {"name": "rgb_01", "role": "rgb", "width": 32, "height": 24},
        {"name": "ir_00", "role": "ir", "width": 20, "height": 16},
        {"name": "ir_01", "role": "ir", "width": 20, "height": 16},
    ],
    "stereo_pairs": [["ir_00", "ir_01"]],
    "projectors": [{"name": "p0", "position": [0.0, 2.0, 0.0]}],
    "board": {
        "squares_x": 5,
        "squares_y": 7,
        "square_length": 0.04,
        "marker_length": 0.03,
        "dictionary": "DICT_5X5_100",
    },
}


def make_capture(root, frames=(0, 1, 2), rig=RIG):
    root.mkdir(parents=True, exist_ok=True)
    (root / "rig.yaml").write_text(yaml.safe_dump(rig))
    rng = np.random.default_rng(0)
    for camera in rig["cameras"]:
        size = (camera["height"], camera["width"], 3 if camera["role"] == "rgb" else 1)
        for frame in frames:
            write_image(root / camera["role"] / camera["name"] / f"{frame:06d}.png", rng.random(size))
        write_image(root / "background" / camera["role"] / f"{camera['name']}.png", rng.random(size))
    return root


def problems_of(capture, **kwargs):
    with pytest.raises(CaptureError) as error:
        validate_capture(capture, **kwargs)
    return error.value.problems


def test_complete_capture_passes_and_reports(tmp_path):
    capture = read_capture(make_capture(tmp_path / "cap"))
    assert capture.frames == [0, 1, 2]
    assert capture.rig.stereo_pairs == [("ir_00", "ir_01")] and capture.rig.board.squares_y == 7
    validate_capture(capture)
    validate_capture(capture, decode=True)
    report = check_capture_to_file(tmp_path / "cap", [1, 2], tmp_path / "report.json")
    assert report["cameras"] == {"rgb": ["rgb_00", "rgb_01"], "ir": ["ir_00", "ir_01"]} and report["frames"] == [1, 2]


def test_easymocaps_images_folder_serves_as_the_rgb_views(tmp_path):
    root = make_capture(tmp_path / "cap")
    (root / "rgb").rename(root / "images")
    capture = read_capture(root)
    assert (
        capture.frames == [0, 1, 2]
        and capture.view_path("rgb", "rgb_01", 2) == root / "images" / "rgb_01" / "000002.png"
    )
    validate_capture(capture)
    (root / "images" / "rgb_01" / "000002.png").unlink()
    assert problems_of(capture) == [f"{root}/images/rgb_01/000002.png: camera 'rgb_01' frame 2 is missing"]


def test_missing_frame_and_missing_camera_are_named(tmp_path):
    root = make_capture(tmp_path / "cap")
    (root / "rgb" / "rgb_01" / "000001.png").unlink()
    for path in (root / "ir" / "ir_01").iterdir():
        path.unlink()
    (root / "ir" / "ir_01").rmdir()
    problems = problems_of(read_capture(root))
    assert any("rgb_01/000001.png: camera 'rgb_01' frame 1 is missing" in p for p in problems)
    assert any("ir/ir_01: folder of camera 'ir_01' is missing" in p for p in problems)
    assert len(problems) == 2


def test_frames_outside_the_capture_are_missing(tmp_path):
    capture = read_capture(make_capture(tmp_path / "cap"))
    problems = problems_of(capture, frames=[2, 3], roles=("rgb",))
    assert problems == [
        f"{tmp_path}/cap/rgb/rgb_00/000003.png: camera 'rgb_00' frame 3 is missing",
        f"{tmp_path}/cap/rgb/rgb_01/000003.png: camera 'rgb_01' frame 3 is missing",
    ]


def test_undeclared_camera_wrong_size_and_truncated_images(tmp_path):
    root = make_capture(tmp_path / "cap")
    write_image(root / "rgb" / "rgb_99" / "000000.png", np.zeros((24, 32, 3)))
    write_image(root / "rgb" / "rgb_00" / "000002.png", np.zeros((30, 32, 3)))
    truncated = root / "ir" / "ir_00" / "000001.png"
    truncated.write_bytes(truncated.read_bytes()[:-20])
    problems = problems_of(read_capture(root))
    assert any("rgb_99: camera 'rgb_99' is not declared in rig.yaml" in p for p in problems)
    assert any("rgb_00/000002.png: camera 'rgb_00' frame 2 is 32x30, rig.yaml says 32x24" in p for p in problems)
    assert any("ir_00' frame 1" in p and "000001.png: truncated PNG" in p for p in problems)
    assert len(problems) == 3


def test_unreadable_image_found_by_decoding(tmp_path):
    root = make_capture(tmp_path / "cap")
    path = root / "rgb" / "rgb_00" / "000000.png"
    data = bytearray(path.read_bytes())
    data[40:80] = bytes(40)  # corrupt the pixel data, keep the signature and the end chunk
    path.write_bytes(bytes(data))
    problems = problems_of(read_capture(root), decode=True)
    assert len(problems) == 1 and "rgb_00/000000.png" in problems[0]


def test_rig_missing_keys_and_bad_pairs_are_named(tmp_path):
    rig = {key: value for key, value in RIG.items() if key != "board"}
    rig["cameras"] = [dict(RIG["cameras"][0], width=None)] + RIG["cameras"][1:]
    rig["stereo_pairs"] = [["ir_00", "rgb_01"]]
    root = tmp_path / "cap"
    root.mkdir()
    (root / "rig.yaml").write_text(yaml.safe_dump(rig))
    with pytest.raises(CaptureError) as error:
        read_rig(root / "rig.yaml")
    text = str(error.value)
    assert "rig.yaml: top level: 'board' is a required property" in text
    assert "rig.yaml: cameras/0/width: None is not of type 'integer'" in text
    rig = dict(RIG, stereo_pairs=[["ir_00", "rgb_01"]])
    (root / "rig.yaml").write_text(yaml.safe_dump(rig))
    with pytest.raises(CaptureError, match="stereo_pairs: 'rgb_01' is not an IR camera"):
        read_rig(root / "rig.yaml")
    with pytest.raises(CaptureError, match="rig.yaml not found"):
        read_capture(tmp_path)


def test_missing_background_plate_is_named(tmp_path):
    root = make_capture(tmp_path / "cap")
    (root / "background" / "ir" / "ir_00.png").unlink()
    problems = problems_of(read_capture(root))
    assert problems == [f"{root}/background/ir/ir_00.png: background plate of camera 'ir_00' is missing"]
