"""LBS throughput on the CPU: vertices x batch per second, ours vs smplx.lbs.lbs on the same arrays.

Prints TSV rows: implementation, vertices, joints, batch, dtype, seconds per call, vertices x batch per second.
Usage: python benchmarks/lbs_speed.py [--threads N] [--repeats R]
"""

from __future__ import annotations

import argparse
import time

import torch

from smplxlite.body import LBS
from smplxlite.testing import chain_body_model


def seconds_per_call(function, repeats):
    function()
    start = time.perf_counter()
    for _ in range(repeats):
        function()
    return (time.perf_counter() - start) / repeats


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    from smplx.lbs import lbs as reference

    print("implementation\tvertices\tjoints\tbatch\tdtype\tseconds_per_call\tvertex_batch_per_second")
    for joints, per_bone, correctives in ((55, 190, True), (104, 132, False)):
        model = chain_body_model(num_joints=joints, vertices_per_bone=per_bone, pose_correctives=correctives)
        for dtype in (torch.float32,):
            lbs = LBS(model, dtype=dtype)
            posedirs = (
                lbs.posedirs
                if len(lbs.posedirs)
                else lbs.v_template.new_zeros(9 * (joints - 1), 3 * model.num_vertices)
            )
            shapedirs = torch.cat([lbs.shapedirs, lbs.exprdirs], dim=2)
            parents = torch.as_tensor(model.parents)
            for batch in (1, 16, 64):
                betas = torch.randn(batch, model.num_shape, dtype=dtype)
                expression = torch.randn(batch, model.num_expression, dtype=dtype)
                pose = torch.randn(batch, joints, 3, dtype=dtype) * 0.3
                with torch.no_grad():
                    ours = seconds_per_call(lambda: lbs(betas, expression, pose), args.repeats)
                    theirs = seconds_per_call(
                        lambda: reference(
                            torch.cat([betas, expression], 1),
                            pose.reshape(batch, -1),
                            lbs.v_template,
                            shapedirs,
                            posedirs,
                            lbs.J_regressor,
                            parents,
                            lbs.weights,
                        ),
                        args.repeats,
                    )
                for name, seconds in (("smplxlite", ours), ("smplx.lbs", theirs)):
                    rate = model.num_vertices * batch / seconds
                    print(
                        f"{name}\t{model.num_vertices}\t{joints}\t{batch}\t{str(dtype)[6:]}\t{seconds:.5f}\t{rate:.3e}"
                    )


if __name__ == "__main__":
    main()
