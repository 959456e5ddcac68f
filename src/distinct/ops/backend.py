"""Which implementation of the point ops runs: the numpy / scipy / fpsample path on the CPU,
the torch path elsewhere, or the one :func:`use_backend` makes the default (see
:mod:`distinct.ops`); and the shape check the ops share."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from torch import Tensor

BACKENDS = ("auto", "numpy", "torch")
_default_backend = "auto"


@contextlib.contextmanager
def use_backend(backend: str) -> Iterator[None]:
    """Make ``backend`` (one of :data:`BACKENDS`) the default of every op in this block.

    Example: ``with use_backend("torch"): model(x)`` runs a CPU model on the torch path.
    """
    global _default_backend
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    previous, _default_backend = _default_backend, backend
    try:
        yield
    finally:
        _default_backend = previous


def _numpy_path(x: Tensor, backend: str | None) -> bool:
    """True when the CPU (numpy / scipy / fpsample) implementation should run."""
    backend = _default_backend if backend is None else backend
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend == "auto":
        return x.device.type == "cpu"
    return backend == "numpy"


def _check_points(name: str, x: Tensor, dim: int | None = 3) -> None:
    if x.dim() != 3 or (dim is not None and x.shape[-1] != dim):
        want = f"(B, P, {dim})" if dim is not None else "(B, P, C)"
        raise ValueError(f"{name} must have shape {want}, got {tuple(x.shape)}")
