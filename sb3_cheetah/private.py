"""Every private API the package's Python calls, in one place, each with what it falls back to.

torch's (the fast update's kernels) are checked once at import: present in this torch (``torch>=2.3``, the
project's floor) and callable as the fast path calls them; where one is missing or its signature changed, the
public equivalent is used instead, so a newer torch is slower rather than broken. Beside them: the GNU OpenMP
runtime that torch's wheels ship (to reach torch's worker threads), Optuna's storage call for a trial's system
attributes and the logger of its failed-trial warning. The C++ update (``fast/native.cpp``) calls the same ATen
ops as the Python update, through ATen's C++ API for extensions. Subclass state of SB3's own classes
(``_last_obs``, ``_vec_normalize_env``) is the subclasses' own, not listed here.
"""

from __future__ import annotations

import ctypes
import logging
import os
from typing import Any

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


def layer_norm_backward(
    dy: th.Tensor, z: th.Tensor, shape: list[int], mean: th.Tensor, rstd: th.Tensor, gain: Any, shift: Any, mask: list
) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
    """The kernel autograd runs for ``nn.LayerNorm``'s backward (input, gain and shift gradients, as ``mask``
    asks), so the fast update's gradients are the ones SB3's update computes."""
    return th.ops.aten.native_layer_norm_backward(dy, z, shape, mean, rstd, gain, shift, mask)


def gomp_parallel() -> Any | None:
    """``GOMP_parallel(body, data, threads, flags)`` of the GNU OpenMP runtime that torch's wheels ship
    (``torch/lib/libgomp.so.1``), if torch has loaded it; None otherwise (another runtime, or none loaded)."""
    path = os.path.join(os.path.dirname(th.__file__), "lib", "libgomp.so.1")
    try:
        gomp = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_LAZY)  # type: ignore[attr-defined]
        call = gomp.GOMP_parallel
    except (OSError, AttributeError):
        return None
    call.argtypes = [GOMP_BODY, ctypes.c_void_p, ctypes.c_uint, ctypes.c_uint]
    call.restype = None
    return call


GOMP_BODY = ctypes.CFUNCTYPE(None, ctypes.c_void_p)
"""The C type of a ``GOMP_parallel`` body: ``void body(void *data)``."""


def set_trial_system_attr(trial: Any, key: str, value: Any) -> None:
    """Optuna's storage call for a trial's system attributes (its public ``set_system_attr`` is deprecated):
    what optuna-dashboard does not list with the user attributes."""
    trial.study._storage.set_trial_system_attr(trial._trial_id, key, value)


def trial_system_attrs(trial: Any) -> dict[str, Any]:
    """A running trial's system attributes (Optuna's ``Trial`` shows its user attributes only), from the storage."""
    return dict(trial.study._storage.get_trial_system_attrs(trial._trial_id))


OPTUNA_TRIAL_LOGGER = "optuna.study._optimize"
"""The logger of Optuna's "Trial N failed" warning (its private module's name)."""


class _NoInterruptTraceback(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        if record.exc_info and isinstance(record.exc_info[1], KeyboardInterrupt):
            record.exc_info = None  # Ctrl-C is not a fault: the warning's one line, without the traceback
        return True


def quiet_interrupted_trials() -> None:
    """Optuna logs a trial that a Ctrl-C ended with the whole traceback of the interrupt; keep its one line (other
    failures keep theirs). Falls back to Optuna's own output where the logger's name changed."""
    logger = logging.getLogger(OPTUNA_TRIAL_LOGGER)
    if not any(isinstance(f, _NoInterruptTraceback) for f in logger.filters):
        logger.addFilter(_NoInterruptTraceback())
