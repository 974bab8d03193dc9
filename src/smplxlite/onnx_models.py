"""Learned models given by path in the config, run by onnxruntime on the CPU (one session per file and process)."""

from __future__ import annotations

from functools import lru_cache


@lru_cache(maxsize=8)
def onnx_session(path: str, inputs: int):
    """An onnxruntime session of the model at `path`; raises ValueError unless it takes `inputs` inputs."""
    import onnxruntime

    session = onnxruntime.InferenceSession(path, providers=["CPUExecutionProvider"])
    names = [entry.name for entry in session.get_inputs()]
    if len(names) != inputs:
        raise ValueError(f"{path}: expected a model with {inputs} inputs, it has {names}")
    return session
