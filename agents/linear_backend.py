"""The training's linear layers on oneDNN's matrix products, where torch has them.

torch sends a float32 ``nn.Linear`` to its BLAS: MKL in the PyPI wheels. MKL picks its
kernels by CPU vendor, and on this project's 2-core AMD EPYC (Zen 5, AVX-512) it runs at
about the AVX2 bound whatever ``MKL_ENABLE_INSTRUCTIONS`` says; torch's own oneDNN
(``torch.ops.mkldnn``), which the wheels also carry, picks by the instructions the CPU has
(its verbose log: ``brg_matmul:avx512_core``). One thread, a ``(1024, 256) @ (256, 256)``
product as PPO's minibatches make: 1,573-1,732 µs in MKL, 662-734 µs in oneDNN; the input
gradient and the weight gradient alike (docs/performance.md). The matrix products are
two thirds of a PPO update there.

:func:`use_linear_backend` turns a module's ``nn.Linear`` layers into
:class:`agents.onednn_linear.OneDnnLinear` in place: the same parameters (the optimizer
keeps them, ``state_dict`` keeps its keys, a saved policy loads as plain torch), products
over batches of ``agents.onednn_linear.MIN_ROWS`` rows or more on oneDNN, the rest (a
step's few rows, where oneDNN's ~12 µs call overhead is more than the product) as before.
The floats differ from MKL's in the last bits, as one BLAS's do from another's (MKL itself
changes its kernels from CPU to CPU); a run repeats itself bit for bit on one machine with
one thread count either way.
"""

from __future__ import annotations

from typing import Any

# This module loads torch only when called: TrainConfig checks its setting with it.

BACKENDS = ("auto", "onednn", "torch")  # auto: onednn where this torch has it


def onednn_available() -> bool:
    """Whether this torch carries oneDNN's dense linear product on this CPU (False
    without torch)."""
    try:
        import torch
    except ImportError:
        return False

    if not torch.backends.mkldnn.is_available():
        return False
    try:
        torch.ops.mkldnn._linear_pointwise  # noqa: B018  (an op lookup: raises if absent)
    except (AttributeError, RuntimeError):
        return False
    return True


def resolve(backend: str) -> str:
    """The backend ``backend`` means here: "auto" is "onednn" where it is available;
    ValueError for an unknown one, or "onednn" where it is not."""
    if backend not in BACKENDS:
        raise ValueError(f"linear backend must be one of {', '.join(BACKENDS)} "
                         f"(got {backend!r})")
    if backend == "torch":
        return backend
    if onednn_available():
        return "onednn"
    if backend == "onednn":
        raise ValueError("linear backend 'onednn': this torch has no oneDNN linear product "
                         "(torch.ops.mkldnn._linear_pointwise) on this CPU; use 'torch'")
    return "torch"


def use_linear_backend(module: Any, backend: str) -> str:
    """Run ``module``'s linear layers on ``backend`` (:data:`BACKENDS`), in place; returns
    the backend used ("auto" resolved). Only plain ``nn.Linear`` layers change (and back,
    for "torch"); their parameters stay the same objects."""
    used = resolve(backend)
    from torch import nn

    from agents.onednn_linear import OneDnnLinear

    plain, onednn = nn.Linear, OneDnnLinear
    for layer in module.modules():
        if used == "onednn" and type(layer) is plain:
            layer.__class__ = onednn
        elif used == "torch" and type(layer) is onednn:
            layer.__class__ = plain
    return used


__all__ = ["BACKENDS", "onednn_available", "resolve", "use_linear_backend"]
