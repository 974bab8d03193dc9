"""Package attributes imported on first use, for the packages whose torch parts most stages do not need."""

from __future__ import annotations

import importlib
from collections.abc import Callable


def lazy_attributes(package: str, attributes: dict[str, str]) -> Callable[[str], object]:
    """A module-level `__getattr__` (PEP 562) for `package`: `attributes` maps each name to the module that defines
    it, imported when the name is first asked for. torch takes about 2 s to import, and a job that reads cameras
    or keypoints (the capture check, the masks, the triangulation) would otherwise pay it for nothing."""

    def __getattr__(name: str) -> object:
        if name not in attributes:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(attributes[name]), name)

    return __getattr__
