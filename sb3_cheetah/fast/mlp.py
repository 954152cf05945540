"""Hand-written forward and backward passes of a plain ReLU MLP on flat parameters (no autograd graph)."""

from __future__ import annotations

from typing import NamedTuple

import torch as th
from torch import nn

from sb3_cheetah.private import LINEAR_RELU, layer_norm_backward, relu_backward

# oneDNN's fused linear + bias + ReLU beat MKL's addmm + relu_ from batch 128 up and lost below
# (docs/benchmarks.md). The choice depends only on the batch size, so a seeded run computes the same floats.
ONEDNN_MIN_BATCH = 128
# The batch size from which the forward passes use it (never without the op); the C++ step takes the same.
FUSED_FROM = ONEDNN_MIN_BATCH if LINEAR_RELU is not None else 2**62


def _hidden_norms(module: nn.Module) -> list[nn.LayerNorm | None] | None:
    """For Linear ([LayerNorm] ReLU Linear)* [Tanh]: each hidden layer's LayerNorm or None; None for other shapes."""
    layers = list(module)  # type: ignore[call-overload]
    if layers and isinstance(layers[-1], nn.Tanh):
        layers = layers[:-1]
    norms: list[nn.LayerNorm | None] = []
    i = 0
    while i < len(layers) - 1:
        if type(layers[i]) is not nn.Linear:
            return None
        norm = layers[i + 1] if type(layers[i + 1]) is nn.LayerNorm else None
        i += 2 if norm is None else 3
        if norm is not None and (norm.weight is None or len(norm.normalized_shape) != 1):
            return None  # only the affine LayerNorm over the features is written out below
        if i > len(layers) or type(layers[i - 1]) is not nn.ReLU:
            return None
        norms.append(norm)
    return norms if len(layers) == i + 1 and type(layers[i]) is nn.Linear else None


def is_plain_mlp(module: nn.Module) -> bool:
    """Whether ``module`` is Linear ([LayerNorm] ReLU Linear)* [Tanh], the only shape :class:`MLP` computes by hand."""
    return _hidden_norms(module) is not None


class Norm(NamedTuple):
    """A hidden layer's LayerNorm: its (flattened) gain and shift, their gradients and epsilon."""

    shape: list[int]
    gain: th.Tensor
    shift: th.Tensor
    gain_grad: th.Tensor | None
    shift_grad: th.Tensor | None
    eps: float

    @classmethod
    def of(cls, m: nn.LayerNorm) -> Norm:
        assert m.weight is not None and m.bias is not None  # checked by _hidden_norms
        return cls(list(m.normalized_shape), m.weight.data, m.bias.data, m.weight.grad, m.bias.grad, m.eps)


class Saved(NamedTuple):
    """What a forward pass keeps for its backward pass."""

    inputs: list[th.Tensor]
    """The input of each linear layer."""
    normalized: list[tuple[th.Tensor, th.Tensor, th.Tensor] | None]
    """For each hidden layer with a LayerNorm: its input (the linear output), mean and 1/std; else None."""


class MLP:
    """Forward and backward of a plain ReLU MLP (hidden layers optionally layer-normalised before their ReLU), on the
    module's own (flattened) parameters.

    :param module: an ``nn.Sequential`` accepted by :func:`is_plain_mlp`, flattened by
        :func:`~sb3_cheetah.fast.flat.flatten_modules_`
    """

    def __init__(self, module: nn.Module) -> None:
        linears = [m for m in module.modules() if isinstance(m, nn.Linear)]
        # W^T, (in, out) and contiguous as flatten_modules_ stores it; the same for the weight gradients.
        self.weights_t = [m.weight.data.t() for m in linears]
        self.biases = [m.bias.data for m in linears]
        self.weight_grads_t = [None if m.weight.grad is None else m.weight.grad.t() for m in linears]
        self.bias_grads = [m.bias.grad for m in linears]
        if not all(w.is_contiguous() for w in self.weights_t):
            raise ValueError("MLP needs weights stored transposed: flatten the module with flatten_modules_ first")
        norms = _hidden_norms(module)
        if norms is None:
            raise ValueError("MLP computes Linear ([LayerNorm] ReLU Linear)* [Tanh] only")
        self.norms: list[Norm | None] = [None if m is None else Norm.of(m) for m in norms]
        self.tanh = isinstance(list(module)[-1], nn.Tanh)  # type: ignore[call-overload]

    def forward(self, x: th.Tensor) -> tuple[th.Tensor, Saved]:
        """Output and what the backward pass needs."""
        saved = Saved([x], [])
        fused = x.device.type == "cpu" and x.shape[0] >= FUSED_FROM
        for w_t, b, norm in zip(self.weights_t[:-1], self.biases[:-1], self.norms, strict=True):
            if norm is not None:
                z = th.addmm(b, x, w_t)
                x, mean, rstd = th.native_layer_norm(z, norm.shape, norm.gain, norm.shift, norm.eps)
                x = x.relu_()
                saved.normalized.append((z, mean, rstd))
            else:
                x = LINEAR_RELU(x, w_t.t(), b, "relu", [], "") if fused else th.addmm(b, x, w_t).relu_()  # type: ignore[operator]
                saved.normalized.append(None)
            saved.inputs.append(x)
        out = th.addmm(self.biases[-1], x, self.weights_t[-1])
        return (out.tanh_() if self.tanh else out), saved

    def backward(
        self, d_out: th.Tensor, saved: Saved, param_grads: bool = True, input_rows: slice | None = None
    ) -> th.Tensor | None:
        """Back-propagate ``d_out`` (gradient w.r.t. the last linear layer's output, before any tanh).

        With ``param_grads`` the weight and bias gradients (and LayerNorm gains and shifts) are written (not added)
        into the flat gradient. With ``input_rows`` (features of the network's input, i.e. rows of W^T), returns the
        gradient w.r.t. those inputs (else None: the last, input-side product is skipped).
        """
        dz, inputs = d_out, saved.inputs
        for i in range(len(self.weights_t) - 1, -1, -1):
            if param_grads:
                th.mm(inputs[i].t(), dz, out=self.weight_grads_t[i])
                th.sum(dz, 0, out=self.bias_grads[i])
            if i == 0:
                return None if input_rows is None else dz.mm(self.weights_t[0][input_rows].t())
            dz = relu_backward(dz.mm(self.weights_t[i].t()), inputs[i])
            norm, normalized = self.norms[i - 1], saved.normalized[i - 1]
            if norm is not None and normalized is not None:
                dz = self._norm_backward(dz, norm, normalized, param_grads)
        raise AssertionError("unreachable: an MLP has at least one layer")

    @staticmethod
    def _norm_backward(
        dy: th.Tensor, norm: Norm, saved: tuple[th.Tensor, th.Tensor, th.Tensor], param_grads: bool
    ) -> th.Tensor:
        # The kernel autograd runs for nn.LayerNorm, so the gradients are the ones SB3's update computes.
        z, mean, rstd = saved
        write = param_grads and norm.gain_grad is not None and norm.shift_grad is not None
        dz, d_gain, d_shift = layer_norm_backward(
            dy, z, norm.shape, mean, rstd, norm.gain, norm.shift, [True, write, write]
        )
        if write:
            norm.gain_grad.copy_(d_gain)  # type: ignore[union-attr]
            norm.shift_grad.copy_(d_shift)  # type: ignore[union-attr]
        return dz
