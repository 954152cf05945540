"""How many torch threads a training run uses when ``num_threads`` is not given.

The matrices of a DDPG update on MuJoCo are small: at batch 32 a second intra-op thread gains a few percent on an
idle CPU, and OpenMP threads that wait on each other make training several times slower as soon as other programs
share the CPU. So the default is one thread, two only for large updates on a CPU that is idle, and a run that
started with two drops to one when other load appears (never back: a rising and falling thread count would
follow its own load). The thread count does not change the computed numbers.
"""

from __future__ import annotations

import os

# From this many samples per environment step (batch size × gradient steps) a second thread pays on an idle CPU.
TWO_THREADS_FROM = 256


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity mask, e.g. under ``taskset`` or a container's cpuset)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def load_of_others(own_threads: int) -> float:
    """Runnable threads of other programs: the 1-minute load average less this run's own busy threads."""
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else 0.0
    return max(load - own_threads, 0.0)


def default_threads(samples_per_step: int, own_threads: int = 0) -> int:
    """One thread, or two when an environment step's updates reach :data:`TWO_THREADS_FROM` samples and two usable
    CPUs are idle.

    :param samples_per_step: batch size × gradient steps per environment step
    :param own_threads: busy threads of this run already counted in the load average (0 before training)
    """
    wanted = 2 if samples_per_step >= TWO_THREADS_FROM else 1
    idle = usable_cpus() - load_of_others(own_threads)
    return max(1, min(wanted, usable_cpus(), int(idle + 0.5)))
