"""Hand-written forward and backward passes of a plain ReLU MLP on flat parameters (no autograd graph)."""

from __future__ import annotations

import torch as th
from torch import nn

from sb3_cheetah.fast.private import LINEAR_RELU, relu_backward

# oneDNN's fused linear + bias + ReLU beat MKL's addmm + relu_ from batch 128 up and lost below
# (docs/benchmarks.md). The choice depends only on the batch size, so a seeded run computes the same floats.
ONEDNN_MIN_BATCH = 128


def is_plain_mlp(module: nn.Module) -> bool:
    """Whether ``module`` is Linear (ReLU Linear)* [Tanh], the only shape :class:`MLP` computes by hand."""
    layers = list(module)  # type: ignore[call-overload]
    if layers and isinstance(layers[-1], nn.Tanh):
        layers = layers[:-1]
    kinds = [type(m) for m in layers]
    return len(kinds) % 2 == 1 and all(k is (nn.Linear if i % 2 == 0 else nn.ReLU) for i, k in enumerate(kinds))


class MLP:
    """Forward and backward of a plain ReLU MLP, on the module's own (flattened) parameters.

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
        self.tanh = isinstance(list(module)[-1], nn.Tanh)  # type: ignore[call-overload]

    def forward(self, x: th.Tensor) -> tuple[th.Tensor, list[th.Tensor]]:
        """Output and the input of each linear layer (what the backward pass needs)."""
        inputs = [x]
        fused = LINEAR_RELU is not None and x.device.type == "cpu" and x.shape[0] >= ONEDNN_MIN_BATCH
        for w_t, b in zip(self.weights_t[:-1], self.biases[:-1], strict=True):
            x = LINEAR_RELU(x, w_t.t(), b, "relu", [], "") if fused else th.addmm(b, x, w_t).relu_()  # type: ignore[operator]
            inputs.append(x)
        out = th.addmm(self.biases[-1], x, self.weights_t[-1])
        return (out.tanh_() if self.tanh else out), inputs

    def backward(
        self, d_out: th.Tensor, inputs: list[th.Tensor], param_grads: bool = True, input_rows: slice | None = None
    ) -> th.Tensor | None:
        """Back-propagate ``d_out`` (gradient w.r.t. the last linear layer's output, before any tanh).

        With ``param_grads`` the weight and bias gradients are written (not added) into the flat gradient.
        With ``input_rows`` (features of the network's input, i.e. rows of W^T), returns the gradient w.r.t.
        those inputs (else None: the last, input-side product is skipped).
        """
        dz = d_out
        for i in range(len(self.weights_t) - 1, -1, -1):
            if param_grads:
                th.mm(inputs[i].t(), dz, out=self.weight_grads_t[i])
                th.sum(dz, 0, out=self.bias_grads[i])
            if i == 0:
                return None if input_rows is None else dz.mm(self.weights_t[0][input_rows].t())
            dz = relu_backward(dz.mm(self.weights_t[i].t()), inputs[i])
        raise AssertionError("unreachable: an MLP has at least one layer")
