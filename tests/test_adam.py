"""The project's Adam: the numbers of `torch.optim.Adam` (smplxlite.adam; that it imports no compiler package is in
tests/test_imports.py)."""

from __future__ import annotations

import pytest
import torch

from smplxlite.adam import Adam


def _quadratic(points: torch.Tensor, offset: torch.Tensor, step: int) -> torch.Tensor:
    """A loss whose gradient changes with the step, with a parameter left out of every third step."""
    loss = ((points - torch.linspace(-1.0, 1.0, points.numel()).reshape(points.shape)) ** 2).sum() * (1 + 0.1 * step)
    if step % 3:
        loss = loss + (offset**4).sum()
    return loss


def test_the_steps_are_torch_adams_to_the_last_bit():
    torch.manual_seed(0)
    start_points, start_offset = torch.randn(7, 3), torch.randn(5)
    runs = {}
    for name, build in (("torch", torch.optim.Adam), ("ours", Adam)):
        points = torch.nn.Parameter(start_points.clone())
        offset = torch.nn.Parameter(start_offset.clone())
        optimiser = build([{"params": [points], "lr": 0.05}, {"params": [offset], "lr": 2e-3}], lr=1.0)
        for step in range(40):
            optimiser.zero_grad()
            _quadratic(points, offset, step).backward()
            optimiser.step()
        runs[name] = (points.detach(), offset.detach())
    assert not torch.equal(runs["ours"][0], start_points) and not torch.equal(runs["ours"][1], start_offset)
    for ours, theirs in zip(runs["ours"], runs["torch"], strict=True):
        assert torch.equal(ours, theirs), (ours - theirs).abs().max()


def test_a_plain_list_of_tensors_takes_the_default_learning_rate():
    first = torch.nn.Parameter(torch.ones(3))
    optimiser = Adam([first], lr=0.1)
    first.sum().backward()
    optimiser.step()
    # Adam's first step moves every coordinate by the learning rate, whatever the gradient's size
    torch.testing.assert_close(first.detach(), torch.full((3,), 0.9))
    with pytest.raises(ValueError, match="no parameters"):
        Adam([])
