"""Hand-written forward and backward passes of a plain ReLU MLP on flat parameters (no autograd graph)."""

from __future__ import annotations

from typing import NamedTuple

import torch as th
from sb3_contrib.common.torch_layers import BatchRenorm
from torch import nn

from sb3_cheetah.fast import renorm
from sb3_cheetah.policies import PreTanhPenalty
from sb3_cheetah.private import LINEAR_RELU, layer_norm_backward, relu_backward

# oneDNN's fused linear + bias + ReLU beat MKL's addmm + relu_ from batch 128 up and lost below
# (docs/benchmarks.md). The choice depends only on the batch size, so a seeded run computes the same floats.
ONEDNN_MIN_BATCH = 128
# The batch size from which the forward passes use it (never without the op); the C++ step takes the same.
FUSED_FROM = ONEDNN_MIN_BATCH if LINEAR_RELU is not None else 2**62


def _structure(module: nn.Module) -> tuple[list[BatchRenorm | None], list[nn.LayerNorm | None]] | None:
    """For ([BatchRenorm] Linear [LayerNorm] ReLU)* [BatchRenorm] Linear [[PreTanhPenalty] Tanh]: each linear
    layer's batch renormalisation (of its input) or None, and each hidden layer's LayerNorm or None; None for other
    shapes."""
    layers = list(module)  # type: ignore[call-overload]
    if layers and isinstance(layers[-1], nn.Tanh):
        layers = layers[:-1]
        if layers and isinstance(layers[-1], PreTanhPenalty):
            layers = layers[:-1]
    pre: list[BatchRenorm | None] = []
    norms: list[nn.LayerNorm | None] = []
    i = 0
    while True:
        renorm = layers[i] if i < len(layers) and isinstance(layers[i], BatchRenorm) else None
        if renorm is not None and not renorm.affine:
            return None  # only the affine batch renormalisation is written out (fast.renorm)
        i += renorm is not None
        if i >= len(layers) or type(layers[i]) is not nn.Linear:
            return None
        pre.append(renorm)
        i += 1
        if i == len(layers):
            return pre, norms
        norm = layers[i] if type(layers[i]) is nn.LayerNorm else None
        if norm is not None and (norm.weight is None or len(norm.normalized_shape) != 1):
            return None  # only the affine LayerNorm over the features is written out below
        i += norm is not None
        if i >= len(layers) or type(layers[i]) is not nn.ReLU:
            return None
        norms.append(norm)
        i += 1


def is_plain_mlp(module: nn.Module) -> bool:
    """Whether ``module`` is ([BatchRenorm] Linear [LayerNorm] ReLU)* [BatchRenorm] Linear [Tanh], the only shape
    :class:`MLP` computes by hand."""
    return _structure(module) is not None


def has_batch_renorm(module: nn.Module) -> bool:
    """Whether a plain MLP batch-renormalises some linear layer's input (the C++ step does not cover it)."""
    found = _structure(module)
    return found is not None and any(r is not None for r in found[0])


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
    renormalized: list[renorm.Stats | None]
    """For each linear layer whose input is batch-renormalised: what :func:`renorm.backward` needs; else None."""
    pre_tanh: list[th.Tensor]
    """With a pre-tanh penalty: the last linear layer's output (before the tanh); else empty."""


class MLP:
    """Forward and backward of a plain ReLU MLP (hidden layers optionally layer-normalised before their ReLU, linear
    layers' inputs optionally batch-renormalised), on the module's own (flattened) parameters.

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
        found = _structure(module)
        if found is None:
            raise ValueError("MLP computes ([BatchRenorm] Linear [LayerNorm] ReLU)* [BatchRenorm] Linear [Tanh] only")
        self.renorms, norms = found
        self.norms: list[Norm | None] = [None if m is None else Norm.of(m) for m in norms]
        self.tanh = isinstance(list(module)[-1], nn.Tanh)  # type: ignore[call-overload]
        before = list(module)[-2] if self.tanh and len(module) > 1 else None  # type: ignore[arg-type, call-overload]
        self.penalty = before.penalty if isinstance(before, PreTanhPenalty) else 0.0  # λ of PreTanhPenalty

    def _renorm(self, i: int, x: th.Tensor, saved: Saved, training: bool) -> th.Tensor:
        layer = self.renorms[i]
        if layer is None:
            saved.renormalized.append(None)
            return x
        x, stats = renorm.forward(layer, x, training)
        saved.renormalized.append(stats)
        return x

    def forward(self, x: th.Tensor, training: bool = True) -> tuple[th.Tensor, Saved]:
        """Output and what the backward pass needs; ``training``: batch renormalisations use (and move) the batch's
        statistics, else their running ones (as the module's training mode does)."""
        saved = Saved([], [], [], [])
        x = self._renorm(0, x, saved, training)
        saved.inputs.append(x)
        fused = x.device.type == "cpu" and x.shape[0] >= FUSED_FROM
        for i, (w_t, b, norm) in enumerate(zip(self.weights_t[:-1], self.biases[:-1], self.norms, strict=True)):
            if norm is not None:
                z = th.addmm(b, x, w_t)
                x, mean, rstd = th.native_layer_norm(z, norm.shape, norm.gain, norm.shift, norm.eps)
                x = x.relu_()
                saved.normalized.append((z, mean, rstd))
            else:
                x = LINEAR_RELU(x, w_t.t(), b, "relu", [], "") if fused else th.addmm(b, x, w_t).relu_()  # type: ignore[operator]
                saved.normalized.append(None)
            x = self._renorm(i + 1, x, saved, training)
            saved.inputs.append(x)
        out = th.addmm(self.biases[-1], x, self.weights_t[-1])
        if self.penalty:
            saved.pre_tanh.append(out.clone())
        return (out.tanh_() if self.tanh else out), saved

    def backward(
        self, d_out: th.Tensor, saved: Saved, param_grads: bool = True, input_rows: slice | None = None
    ) -> th.Tensor | None:
        """Back-propagate ``d_out`` (gradient w.r.t. the last linear layer's output, before any tanh), to which a
        pre-tanh penalty adds its own, 2λu / numel(u) (:class:`~sb3_cheetah.policies.PreTanhPenalty`'s backward).

        With ``param_grads`` the weight and bias gradients (and LayerNorm gains and shifts) are written (not added)
        into the flat gradient. With ``input_rows`` (features of the network's input, i.e. rows of W^T), returns the
        gradient w.r.t. those inputs (else None: the last, input-side product is skipped).
        """
        dz, inputs = d_out, saved.inputs
        if saved.pre_tanh:
            u = saved.pre_tanh[0]
            dz = d_out + u * (2.0 * self.penalty / u.numel())  # as PreTanhPenalty's backward computes it
        for i in range(len(self.weights_t) - 1, -1, -1):
            if param_grads:
                th.mm(inputs[i].t(), dz, out=self.weight_grads_t[i])
                th.sum(dz, 0, out=self.bias_grads[i])
            layer, stats = self.renorms[i], saved.renormalized[i]
            if i == 0 and (layer is None or stats is None):
                return None if input_rows is None else dz.mm(self.weights_t[0][input_rows].t())
            if i == 0:  # the input's renormalisation: its scale and shift, and the input's gradient through it
                if not param_grads and input_rows is None:
                    return None
                d_in = renorm.backward(layer, dz.mm(self.weights_t[0].t()), stats, param_grads)  # type: ignore[arg-type]
                return None if input_rows is None else d_in[:, input_rows]
            dz = dz.mm(self.weights_t[i].t())
            if layer is not None and stats is not None:
                dz = renorm.backward(layer, dz, stats, param_grads)
                dz = relu_backward(dz, stats.x)  # the renormalisation's input is the ReLU's output
            else:
                dz = relu_backward(dz, inputs[i])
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
