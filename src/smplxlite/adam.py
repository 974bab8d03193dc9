"""Adam for the short optimisations of one-frame jobs (docs/architecture.md).

The first `torch.optim` optimiser a process builds imports PyTorch's compiler package (`torch._dynamo`, through the
`_disable_dynamo` wrapper of `Optimizer.add_param_group`; torch 2.13 has no switch for it): 0.7 to 1.9 s on 2 cores
with the load, up to a fifth of a one-frame Lite-D texture job, paid by every fresh process. This is the update of
`torch.optim.Adam`'s single-tensor path without weight decay, AMSGrad or maximisation, step for step the same
numbers (`tests/test_adam.py` checks them against it, `tests/test_imports.py` the imports), and it imports nothing.
Training that needs a scheduler or a checkpointed optimiser state keeps `torch.optim` (`smplxlite.avatar.train`).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import torch


class Adam:
    """Adam (Kingma and Ba, 2015) over parameter groups.

    `params` is a sequence of tensors, or of groups `{"params": [...], "lr": ...}` as for `torch.optim.Adam`; a
    group without "lr" takes `lr`. Parameters without a gradient at a step are left as they are.
    """

    def __init__(
        self,
        params: Iterable[torch.Tensor] | Iterable[dict],
        lr: float = 1e-3,
        betas: tuple[float, float] = (0.9, 0.999),
        eps: float = 1e-8,
    ) -> None:
        items = list(params)
        if not items:
            raise ValueError("Adam got no parameters")
        groups = items if isinstance(items[0], dict) else [{"params": items}]
        self.groups = [{"params": list(group["params"]), "lr": float(group.get("lr", lr))} for group in groups]
        self.beta1, self.beta2 = betas
        self.eps = eps
        self.state: dict[torch.Tensor, tuple[int, torch.Tensor, torch.Tensor]] = {}

    @property
    def parameters(self) -> Sequence[torch.Tensor]:
        """Every parameter of every group, in order."""
        return [param for group in self.groups for param in group["params"]]

    def zero_grad(self) -> None:
        """Drop the gradients (to None, as `torch.optim` does by default)."""
        for param in self.parameters:
            param.grad = None

    @torch.no_grad()
    def step(self) -> None:
        """One update of every parameter that has a gradient."""
        for group in self.groups:
            for param in group["params"]:
                if param.grad is None:
                    continue
                count, mean, square = self.state.get(param) or (0, torch.zeros_like(param), torch.zeros_like(param))
                count += 1
                mean.lerp_(param.grad, 1 - self.beta1)
                square.mul_(self.beta2).addcmul_(param.grad, param.grad, value=1 - self.beta2)
                step_size = group["lr"] / (1 - self.beta1**count)
                denominator = (square.sqrt() / (1 - self.beta2**count) ** 0.5).add_(self.eps)
                param.addcdiv_(mean, denominator, value=-step_size)
                self.state[param] = (count, mean, square)
