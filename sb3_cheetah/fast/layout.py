"""Optimizer state between the fast path's flat layout and torch's standard one, one entry per parameter.

The fast update's optimizers each hold one flat parameter (:func:`~sb3_cheetah.fast.flat.flatten_modules_`), so
their ``state_dict()`` has one parameter per group, with each linear weight's moments stored transposed. SB3's own
policies build their optimizers over ``module.parameters()``, and ``load_state_dict`` refuses a group of another
size. :func:`per_parameter` writes the flat state in that standard form (what a model saved by SB3's
:class:`~stable_baselines3.DDPG` holds), so any SB3 loads a saved zip; :func:`flat` reads it back. Both are copies
of the same floats, so a save and a load change no number.
"""

from __future__ import annotations

import copy
from typing import Any

import torch as th
from torch import nn


def _pieces(flat_value: th.Tensor, params: list[nn.Parameter]) -> list[th.Tensor]:
    """``flat_value``'s slices in the shapes of ``params`` (a linear weight's slice is stored as (in, out))."""
    pieces, offset = [], 0
    for p in params:
        n = p.numel()
        piece = flat_value[offset : offset + n]
        # Copies, never views of the flat state (``contiguous()`` would return a (1, n) weight's view as it is).
        shaped = piece.view(p.shape[1], p.shape[0]).t() if p.dim() == 2 else piece.view_as(p)
        pieces.append(shaped.clone(memory_format=th.contiguous_format))
        offset += n
    return pieces


def per_parameter(state_dict: dict[str, Any], params: list[nn.Parameter]) -> dict[str, Any]:
    """A flat optimizer's ``state_dict()`` as the one an optimizer over ``params`` (in this order) would have.

    A state tensor of the flat parameter's size (Adam's moments, RMSprop's averages, a momentum buffer) is cut into
    one tensor per parameter; any other value (Adam's step counter, a ``None`` buffer) is copied to each.

    :param state_dict: the optimizer's ``state_dict()``, one group holding one parameter
    :param params: the module's parameters that the flat parameter holds, in their storage order
    """
    groups = state_dict["param_groups"]
    if len(groups) != 1 or len(groups[0]["params"]) != 1:
        return state_dict  # already per parameter
    total = sum(p.numel() for p in params)
    state: dict[int, dict[str, Any]] = {i: {} for i in range(len(params))} if state_dict["state"] else {}
    for key, value in next(iter(state_dict["state"].values()), {}).items():
        if isinstance(value, th.Tensor) and value.numel() == total and value.dim() == 1:
            values = _pieces(value, params)
        else:
            values = [value.clone() if isinstance(value, th.Tensor) else copy.copy(value) for _ in params]
        for i, v in enumerate(values):
            state[i][key] = v
    group = {**groups[0], "params": list(range(len(params)))}
    return {"state": state, "param_groups": [group]}


def flat(state_dict: dict[str, Any], params: list[nn.Parameter]) -> dict[str, Any]:
    """The inverse of :func:`per_parameter`: a per-parameter ``state_dict`` for an optimizer over one flat parameter.

    A dict that already has one parameter (the flat layout of earlier saves) is returned as it is.
    """
    groups = state_dict["param_groups"]
    if len(groups) == 1 and len(groups[0]["params"]) == 1:
        return state_dict
    if len(groups) != 1 or len(groups[0]["params"]) != len(params):
        raise ValueError(
            f"optimizer state for {sum(len(g['params']) for g in groups)} parameters in {len(groups)} groups: "
            f"this network has {len(params)} parameters in one group"
        )
    ids = groups[0]["params"]
    states = [state_dict["state"].get(i) for i in ids]
    merged: dict[str, Any] = {}
    if all(s is not None for s in states) and states:
        for key, first in states[0].items():  # type: ignore[union-attr]
            values = [s[key] for s in states]  # type: ignore[index]
            if isinstance(first, th.Tensor) and all(v.shape == p.shape for v, p in zip(values, params, strict=True)):
                merged[key] = th.cat([v.t().reshape(-1) if v.dim() == 2 else v.reshape(-1) for v in values])
            else:
                merged[key] = first
    return {"state": {0: merged} if merged else {}, "param_groups": [{**groups[0], "params": [0]}]}
