"""How far the synthetic world's loose garments move with the pose (`garment_slack`, docs/synthetic.md): for each
slack, over the frames of a captures sheet posed by the generator's own motions (no capture is rendered), the posed
cloth against the same cloth skinned as the body (RMS per garment vertex, 99th percentile, most, millimetres), the
ratio of the most stretched and the most compressed mesh edge (0.1 and 99.9 percentiles), and the cloth's own
pose-dependent rest-pose offsets (the loose cloth un-posed by the body's skinning) of the test frames about the
training frames' mean, RMS per vertex (mm). Prints TSV rows; `--picture` draws the motion on four frames.

    python benchmarks/loose_garments.py [--subject s02] [--slack 0.05 0.1 0.15 0.2]
        [--captures config/avatar_benchmark/captures.tsv] [--picture docs/images/loose_garments.png]

Needs the converted anny model (resources/body_models/anny/model.npz, made by `make demo`).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pandas as pd
import torch

from smplxlite.body import LBS, load_body_model
from smplxlite.mesh import adjacency, vertex_normals
from smplxlite.synthetic import SyntheticSettings
from smplxlite.synthetic.generate import capture_motion, clip_length
from smplxlite.synthetic.subjects import SKIN, dress, garment_weights, subject


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", default="resources/body_models/anny/model.npz")
    parser.add_argument("--subject", default="s02")
    parser.add_argument("--slack", nargs="+", type=float, default=[0.05, 0.1, 0.15, 0.2])
    parser.add_argument("--captures", default="config/avatar_benchmark/captures.tsv")
    parser.add_argument("--picture", help="a PNG of the cloth's motion on four frames at the last slack")
    arguments = parser.parse_args()
    torch.set_num_threads(2)
    body = load_body_model(arguments.model)
    settings = SyntheticSettings.from_config({"preset": "demo"})
    lbs = LBS(body, dtype=torch.float64)
    person = subject(arguments.subject)
    betas = torch.as_tensor(person.betas(body.num_shape)[None])
    vertices = lbs(betas=betas).v_shaped[0].numpy()
    joints = body.J_regressor @ vertices
    garments = dress(body, person, vertices, vertex_normals(vertices, body.f), joints)
    dressed = garments.labels != SKIN
    edges = adjacency(np.asarray(body.f), len(vertices)).tocoo()
    sheet = pd.read_csv(arguments.captures, sep="\t")
    sheet = sheet[sheet.subject == arguments.subject]
    frames = []  # (action, frame, split, LBS output)
    for row in sheet.itertuples():
        wanted = list(range(int(row.first_frame), int(row.last_frame) + 1))
        motion = capture_motion(settings, body, arguments.subject, row.action, clip_length(settings, wanted), joints)
        for frame in wanted:
            output = lbs(betas=betas, pose=torch.as_tensor(motion.rotations[frame][None]))
            frames.append((row.action, frame, row.split, output))
    # the cloth skinned as the body, and its edge lengths, do not depend on the slack
    clothed = [output.v_shaped + torch.as_tensor(garments.offsets)[None] for _, _, _, output in frames]
    tight = [lbs.repose(rest, output)[0].numpy() for rest, (_, _, _, output) in zip(clothed, frames)]
    tight_lengths = [_edge_lengths(points, edges) for points in tight]
    train = np.array([split == "train" for _, _, split, _ in frames])
    print(
        "slack_m\tframes\tweights_s\tmove_rms_mm\tmove_p99_mm\tmove_max_mm\tstretch_p0.1\tstretch_p99.9\toffsets_test_mm"
    )
    for slack in arguments.slack:
        start = time.perf_counter()
        weights = torch.as_tensor(garment_weights(body, garments, vertices, slack))
        seconds = time.perf_counter() - start
        moves, stretches, offsets, posed = [], [], [], []
        for k, (_, _, _, output) in enumerate(frames):
            loose = lbs.repose(clothed[k], output, weights)
            points = loose[0].numpy()
            moves.append(np.linalg.norm(points - tight[k], axis=1))
            stretches.append(_edge_lengths(points, edges) / tight_lengths[k])
            offsets.append((lbs.inverse(loose, output) - clothed[k])[0].numpy())
            posed.append(points)
        move = np.concatenate([m[dressed] for m in moves])
        stretch = np.concatenate(stretches)
        offsets = np.stack(offsets)
        test = offsets[~train] - offsets[train].mean(0)
        print(
            f"{slack:g}\t{len(frames)}\t{seconds:.2f}\t{1000 * np.sqrt((move**2).mean()):.2f}"
            f"\t{1000 * np.percentile(move, 99):.1f}\t{1000 * move.max():.1f}\t{np.percentile(stretch, 0.1):.2f}"
            f"\t{np.percentile(stretch, 99.9):.2f}\t{1000 * np.sqrt((test**2).sum(-1).mean()):.2f}"
        )
    if arguments.picture:
        _picture(arguments.picture, frames, moves, posed, slack)


def _edge_lengths(points: np.ndarray, edges) -> np.ndarray:
    """Lengths of the mesh edges (a COO adjacency) of vertices points (N, 3)."""
    return np.linalg.norm(points[edges.row] - points[edges.col], axis=1)


def _picture(path: str, frames: list, moves: list, posed: list, slack: float) -> None:
    """Four frames (the ones that move most, of different actions) from the front, each vertex coloured by how far
    the loose cloth lies from the cloth skinned as the body (mm)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    order, chosen, actions = np.argsort([-m.max() for m in moves]), [], set()
    for k in order:
        if frames[k][0] not in actions:
            chosen.append(k)
            actions.add(frames[k][0])
        if len(chosen) == 4:
            break
    figure, axes = plt.subplots(1, 4, figsize=(14, 6))
    for axis, k in zip(axes, chosen):
        points, move = posed[k], 1000 * moves[k]
        back_to_front = np.argsort(points[:, 2])
        dots = axis.scatter(
            points[back_to_front, 0],
            points[back_to_front, 1],
            c=move[back_to_front],
            s=2,
            cmap="inferno",
            vmin=0,
            vmax=30,
        )
        axis.set_aspect("equal")
        axis.set_axis_off()
        axis.set_title(f"{frames[k][0]} {frames[k][1]}: most {move.max():.0f} mm")
    figure.colorbar(dots, ax=axes, label=f"loose ({slack:g} m of slack) against skinned as the body, mm")
    figure.savefig(path, dpi=80)


if __name__ == "__main__":
    main()
