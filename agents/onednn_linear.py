"""``nn.Linear`` on oneDNN's matrix products, forward and backward (agents.linear_backend
says why and when)."""

from __future__ import annotations

from typing import Any

import torch
from torch import nn
from torch.autograd.function import once_differentiable

MIN_ROWS = 64  # rows; below it torch's own product (oneDNN's ~12 µs call overhead dominates)


def _product(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None) -> torch.Tensor:
    """``x @ weight.T + bias`` on oneDNN: dense tensors in and out, views (a transpose)
    read as they are."""
    return torch.ops.mkldnn._linear_pointwise(x, weight, bias, "none", [], "")


class OneDnnLinearFunction(torch.autograd.Function):
    """y = x Wᵀ + b and its gradients, each product on oneDNN; the bias's gradient is the
    column sum, as torch's own ``addmm`` backward takes it."""

    @staticmethod
    def forward(ctx: Any, x: torch.Tensor, weight: torch.Tensor,
                bias: torch.Tensor | None) -> torch.Tensor:
        ctx.save_for_backward(x, weight)
        ctx.has_bias = bias is not None
        return _product(x, weight, bias)

    @staticmethod
    @once_differentiable
    def backward(ctx: Any, grad: torch.Tensor) -> tuple:
        x, weight = ctx.saved_tensors
        grad_x = grad_w = grad_b = None
        if ctx.needs_input_grad[0]:
            grad_x = _product(grad, weight.t(), None)  # grad @ W
        if ctx.needs_input_grad[1]:
            grad_w = _product(grad.t(), x.t(), None)  # gradᵀ @ x
        if ctx.has_bias and ctx.needs_input_grad[2]:
            grad_b = grad.sum(0)
        return grad_x, grad_w, grad_b


class OneDnnLinear(nn.Linear):
    """An ``nn.Linear`` whose products over batches of ``MIN_ROWS`` rows or more (2-D,
    float32, on the CPU) run on oneDNN; any other input as ``nn.Linear`` runs it."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if (x.dim() == 2 and x.shape[0] >= MIN_ROWS and x.dtype == torch.float32
                and self.weight.dtype == torch.float32 and x.device.type == "cpu"):
            return OneDnnLinearFunction.apply(x, self.weight, self.bias)
        return super().forward(x)


__all__ = ["MIN_ROWS", "OneDnnLinear", "OneDnnLinearFunction"]
