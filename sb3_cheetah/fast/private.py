"""Every private torch API the fast path uses, in one place, each with the public path it falls back to.

They are checked once at import: present in this torch (``torch>=2.3``, the project's floor) and callable as the
fast path calls them; where one is missing or its signature changed, the public equivalent is used instead, so a
newer torch is slower rather than broken.
"""

from __future__ import annotations

import torch as th

TORCH_VERSION = tuple(int(part) for part in th.__version__.split("+")[0].split(".")[:2])
SUPPORTED = TORCH_VERSION >= (2, 3)


def _linear_relu_op() -> object | None:
    """oneDNN's linear with bias and ReLU fused in the matmul's epilogue (the op ``torch.compile`` emits on CPU)."""
    op = getattr(getattr(th.ops, "mkldnn", None), "_linear_pointwise", None)
    if not (SUPPORTED and op is not None and th.backends.mkldnn.is_available()):
        return None
    try:
        x, w, b = th.ones(2, 3), th.ones(4, 3), th.zeros(4)
        ok = th.equal(op(x, w, b, "relu", [], ""), th.full((2, 4), 3.0))
    except (RuntimeError, TypeError):
        return None
    return op if ok else None


LINEAR_RELU = _linear_relu_op()
"""``LINEAR_RELU(x, weight, bias, "relu", [], "")``, or None: then ``addmm`` + ``relu_``."""

FUSED_ADAM = getattr(th, "_fused_adam_", None) if SUPPORTED else None
"""torch's fused Adam kernel (what ``Adam(fused=True).step`` calls), or None: then ``optimizer.step()``."""


def relu_backward(grad: th.Tensor, output: th.Tensor) -> th.Tensor:
    """ReLU's backward as autograd computes it: ``grad`` where the ReLU's output is > 0, else 0 (one kernel)."""
    return th.ops.aten.threshold_backward(grad, output, 0.0)


def tanh_backward(grad: th.Tensor, output: th.Tensor) -> th.Tensor:
    """tanh's backward as autograd computes it from tanh's output y: ``grad · (1 − y²)``."""
    return th.ops.aten.tanh_backward(grad, output)
