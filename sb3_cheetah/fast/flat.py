"""Flat parameter storage: several networks' parameters (and gradients) as views of one tensor, and optimizer steps
over one flat parameter."""

from __future__ import annotations

import inspect

import torch as th
from torch import nn

from sb3_cheetah.private import FUSED_ADAM


def flatten_modules_(modules: list[nn.Module], with_grad: bool) -> tuple[th.Tensor, list[nn.Parameter]]:
    """Move the parameters of ``modules`` into one storage; return it and one flat parameter per module.

    Each module's parameters become views of its flat parameter, which is a slice of the storage, so in-place
    writes to the module's parameters (``load_state_dict``, SB3's ``set_parameters``) land in the storage and the
    other way round. Linear weights are stored transposed, (in, out) row-major: the forward pass ``x @ W^T`` and
    the weight gradient ``x^T @ dz`` are then products of contiguous matrices, the faster case for MKL. With
    ``with_grad``, each parameter's gradient is the matching view of one flat gradient storage.
    """
    params = [list(m.parameters()) for m in modules]
    total = sum(p.numel() for ps in params for p in ps)
    first = params[0][0]
    storage = th.empty(total, dtype=first.dtype, device=first.device)
    grad_storage = th.zeros_like(storage) if with_grad else None
    flats: list[nn.Parameter] = []
    offset = 0
    for ps in params:
        size = sum(p.numel() for p in ps)
        flat = nn.Parameter(storage[offset : offset + size])  # shares the storage
        flat.grad = None if grad_storage is None else grad_storage[offset : offset + size]
        flats.append(flat)
        for p in ps:
            n = p.numel()
            views = [storage[offset : offset + n]] + (
                [] if grad_storage is None else [grad_storage[offset : offset + n]]
            )
            if p.dim() == 2:  # a Linear weight (out, in), stored as (in, out)
                views = [v.view(p.shape[1], p.shape[0]).t() for v in views]
            else:
                views = [v.view_as(p) for v in views]
            views[0].copy_(p.detach())
            p.data = views[0]
            if grad_storage is not None:
                p.grad = views[1]
            offset += n
    return storage, flats


def make_optimizer(
    optimizer_class: type[th.optim.Optimizer], param: nn.Parameter, lr: float, kwargs: dict
) -> th.optim.Optimizer:
    """An optimizer over one flat parameter, fused where the class offers it and the user did not choose."""
    kwargs = dict(kwargs)
    if "fused" in inspect.signature(optimizer_class).parameters and "foreach" not in kwargs:
        kwargs.setdefault("fused", True)
    return optimizer_class([param], lr=lr, **kwargs)  # type: ignore[call-arg]


class OptimizerStep:
    """``optimizer.step()`` for an optimizer over one flat parameter, without the Python around the kernel.

    For a plain fused :class:`torch.optim.Adam` (the default) it calls the fused kernel directly with the
    optimizer's own state and hyperparameters (what ``Adam.step`` does, less its hooks, grouping and checks, which
    cost more than the kernel for networks this size); the state stays in the optimizer, so SB3 saves and loads it
    as usual. The first step, and any other optimizer or setting, goes through ``optimizer.step()``.

    :param optimizer: the optimizer, with one param group holding one parameter
    """

    def __init__(self, optimizer: th.optim.Optimizer) -> None:
        self.optimizer = optimizer
        g = optimizer.param_groups[0]
        self.param = g["params"][0]
        self.data, self.grad = self.param.data, self.param.grad
        self.direct = (
            FUSED_ADAM is not None
            and type(optimizer) is th.optim.Adam
            and len(optimizer.param_groups) == 1
            and len(g["params"]) == 1
            and bool(g.get("fused"))
            and not (g.get("capturable") or g.get("differentiable") or g.get("decoupled_weight_decay"))
            and not isinstance(g["lr"], th.Tensor)
            and getattr(optimizer, "grad_scale", None) is None
            and getattr(optimizer, "found_inf", None) is None
        )

    def fused_state(self) -> tuple[list[th.Tensor], list[float]] | None:
        """For a direct fused Adam step without amsgrad or maximize: [parameter, gradient, exp_avg, exp_avg_sq,
        step] and [lr, β1, β2, weight decay, eps], what the C++ update needs; else None."""
        state = self.optimizer.state.get(self.param)
        if not self.direct or not state:
            return None
        g = self.optimizer.param_groups[0]  # not cached: load_state_dict replaces the group dicts
        if g["amsgrad"] or g["maximize"]:
            return None
        beta1, beta2 = g["betas"]
        tensors = [self.data, self.grad, state["exp_avg"], state["exp_avg_sq"], state["step"]]
        return tensors, [g["lr"], beta1, beta2, g["weight_decay"], g["eps"]]

    def __call__(self) -> None:
        state = self.optimizer.state.get(self.param)
        if not self.direct or not state:
            self.optimizer.step()  # also creates the state on the first step
            return
        g = self.optimizer.param_groups[0]  # not cached: load_state_dict replaces the group dicts
        step = state["step"]
        step.add_(1)
        beta1, beta2 = g["betas"]
        FUSED_ADAM(  # type: ignore[misc]
            [self.data],
            [self.grad],
            [state["exp_avg"]],
            [state["exp_avg_sq"]],
            [state["max_exp_avg_sq"]] if g["amsgrad"] else [],
            [step],
            amsgrad=g["amsgrad"],
            lr=g["lr"],
            beta1=beta1,
            beta2=beta2,
            weight_decay=g["weight_decay"],
            eps=g["eps"],
            maximize=g["maximize"],
            grad_scale=None,
            found_inf=None,
        )
