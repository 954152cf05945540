""":class:`~sb3_cheetah.fast.update.FastUpdate`'s step as one C++ call (``native.cpp``), compiled on first use.

The C++ step calls the same ATen ops on the same tensors in the same order as the Python step, so it computes the
same floats (``tests/test_fast.py`` checks that to the bit); what it saves is the interpreter between the ops
(its gain: ``fast-1t`` against ``fast-py`` in ``docs/benchmarks.md``). With ``two_threads`` (batches below
:data:`~sb3_cheetah.threads.OWN_THREADS_BELOW`) it runs the update's independent ops on a second thread of its
own, each op whole on one thread (so again the same floats; its gain: ``fast`` against ``fast-1t``); when the two
threads stall on each other (other programs busy on the CPU) it goes back to one. From that batch size up it runs
on torch's intra-op threads, as the Python step does.
torch's extension loader compiles it once per machine, torch installation, ninja and source (30–90 s, with the C++
compiler and ninja, announced in one line; the build is kept in :func:`build_directory`, which every install of the
same source with the same torch shares), on the first training step: loading a model to replay it builds nothing.
Where that fails (no compiler), or with ``SB3_CHEETAH_NATIVE=0``, the Python step runs, with one warning in the
first case.
"""

from __future__ import annotations

import fcntl
import functools
import hashlib
import os
import shutil
import sys
import warnings
from pathlib import Path
from typing import Any

import torch as th

from sb3_cheetah.fast.mlp import MLP

_SOURCE = Path(__file__).with_name("native.cpp")


@functools.cache
def module() -> Any | None:
    """The compiled extension, or None (disabled, or it could not be built: then a warning, once)."""
    return _build()


def build_directory(source: bytes | None = None, torch_dir: str | None = None, ninja: str | None = None) -> Path:
    """Where the extension is built: ``$TORCH_EXTENSIONS_DIR`` (torch's own setting) or
    ``~/.cache/torch_extensions``, one folder per ``source`` (default: this install's ``native.cpp``), torch
    version, torch installation (default: the imported torch's folder) and ninja (default: the one on ``PATH``,
    which torch's loader runs), named by their hash.

    Two installs of this package (two clones, a wheel beside a checkout) in one environment share one build; in two
    environments (two venvs) each has its own, since the build commands name that torch's headers and libraries
    (ninja rebuilds when a command changes); with different sources they build side by side. The source is
    compiled from a copy inside the folder, so the commands do not name the install's path either. Two ninjas
    (the venv's, run with the venv active, and the system's, run without) build apart too: here (1.13 and 1.11)
    each read the other's build log as a changed command, so in one folder every run that came after the other
    ninja's compiled the update again, holding the build lock for 40-200 s.
    """
    root = os.environ.get("TORCH_EXTENSIONS_DIR") or Path.home() / ".cache" / "torch_extensions"
    key = hashlib.sha256(_SOURCE.read_bytes() if source is None else source)
    key.update(str(Path(th.__file__).resolve().parent if torch_dir is None else torch_dir).encode())
    found = shutil.which("ninja") if ninja is None else ninja
    key.update(str(Path(found).resolve() if found else "").encode())
    torch_version = th.__version__.replace(".", "_").replace("+", "_")
    return Path(root) / f"sb3_cheetah_update_{torch_version}_{key.hexdigest()[:12]}"


def _build() -> Any | None:
    if os.environ.get("SB3_CHEETAH_NATIVE", "1") == "0":
        return None
    try:
        from torch.utils.cpp_extension import load

        folder = build_directory()
        folder.mkdir(parents=True, exist_ok=True)
        with open(folder / "sb3_cheetah.flock", "w") as flock:
            # torch's loader takes its lock as a file that only the process that made it removes: one killed while
            # it held it (a training ended by SIGKILL in its first second) would make every later run wait forever.
            # An OS lock dies with its holder; holding it, no other run of ours is building, so a torch lock file
            # found now was left by a killed one.
            fcntl.flock(flock, fcntl.LOCK_EX)
            (folder / "lock").unlink(missing_ok=True)
            source = folder / _SOURCE.name
            if not source.exists():
                partial = source.with_suffix(".tmp")
                partial.write_bytes(_SOURCE.read_bytes())
                partial.replace(source)
            if not any(folder.glob(f"{folder.name}*.so")):
                print(
                    f"sb3_cheetah: building the C++ update once for this torch (30-90 s) in {folder}", file=sys.stderr
                )
            return load(
                name=folder.name,
                sources=[str(source)],
                extra_cflags=["-O2"],
                build_directory=str(folder),
                verbose=False,
            )
    except Exception as error:  # no compiler, no ninja, a build error: the Python step does the same
        first = str(error).strip().splitlines()[:1]
        warnings.warn(f"the C++ update could not be built ({first}); using the Python update", stacklevel=2)
        return None


def applies(device: th.device) -> bool:
    """Whether the C++ step runs on ``device``: the CPU (it calls oneDNN's fused linear + ReLU from the same batch
    size as the Python step, :data:`~sb3_cheetah.fast.mlp.FUSED_FROM`)."""
    return device.type == "cpu"


def net(mlp: MLP) -> Any:
    """``mlp`` as the extension's ``Net`` (the same tensors, not copies; an empty tensor where ``mlp`` has None)."""
    nothing = th.empty(0)

    def each(values: list[Any]) -> list[th.Tensor]:
        return [nothing if v is None else v for v in values]

    def of_norms(field: str) -> list[th.Tensor]:
        return each([None if n is None else getattr(n, field) for n in mlp.norms])

    return module().Net(  # type: ignore[union-attr]
        mlp.weights_t,
        mlp.biases,
        each(mlp.weight_grads_t),
        each(mlp.bias_grads),
        of_norms("gain"),
        of_norms("shift"),
        of_norms("gain_grad"),
        of_norms("shift_grad"),
        [1e-5 if n is None else n.eps for n in mlp.norms],  # unread where a layer has no LayerNorm
        mlp.tanh,
    )
