"""The CPU kind a run ran on, as every record of a run states it.

Two CPU kinds can round float32 arithmetic differently (their vector instructions differ), and a seeded run
repeated on another kind moves as far as a new seed does; so a result is comparable to another only when both
records say which kind made them. A kind is the CPU's model name, its family/model numbers (the model name of a
virtual machine is often generic, "AMD EPYC") and the vector instruction set torch uses on it.
"""

from __future__ import annotations

import functools
import os
import platform
from typing import TypedDict

import torch as th


class CpuKind(TypedDict):
    model_name: str
    family_model: str  # "25/1": /proc/cpuinfo's "cpu family" and "model"
    capability: str  # torch.backends.cpu.get_cpu_capability(): DEFAULT, AVX2, AVX512, ...


def _cpuinfo() -> dict[str, str]:
    """The first processor's fields of /proc/cpuinfo (empty where there is none)."""
    fields: dict[str, str] = {}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if not line.strip():
                    break  # the first processor's block ends
                name, _, value = line.partition(":")
                fields.setdefault(name.strip(), value.strip())
    except OSError:
        pass
    return fields


@functools.cache
def cpu_kind() -> CpuKind:
    """This machine's CPU kind."""
    info = _cpuinfo()
    family, model = info.get("cpu family", "?"), info.get("model", "?")
    return {
        "model_name": info.get("model name") or platform.processor() or "unknown",
        "family_model": f"{family}/{model}",
        "capability": th.backends.cpu.get_cpu_capability(),
    }


def kind_text(kind: CpuKind | None = None) -> str:
    """A kind in one line: ``AMD EPYC (family/model 25/1, AVX2)``."""
    kind = kind or cpu_kind()
    return f"{kind['model_name']} (family/model {kind['family_model']}, {kind['capability']})"


def description() -> str:
    """The kind with the CPU count, torch and Python versions and the load: the header of a benchmark."""
    load = os.getloadavg()[0]
    return (
        f"{kind_text()}, {os.cpu_count()} CPUs, torch {th.__version__}, Python {platform.python_version()}, "
        f"load average {load:.2f}"
    )
