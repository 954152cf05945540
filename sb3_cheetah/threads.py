"""How many torch threads a training run uses when ``num_threads`` is not given.

The matrices of a DDPG update on MuJoCo are small, and threads that wait on each other make training several times
slower as soon as other programs share the CPU. The C++ update's own second thread runs the update's independent
products side by side, each whole on one thread; from batch 256 torch's two threads, which split each product, are
faster. So the default is two threads on an idle CPU where they pay (the C++ update's own below batch 256, torch's
for updates of 256 samples or more per environment step), else one. The C++ update goes back to one thread by
itself as soon as its two stall on each other, and tries two again every 5,000 updates; torch's threads are chosen
again every 5,000 updates from the load of that moment (its own threads not counted, so it does not follow its own
load). The thread count does not change the computed numbers (but for a layer-normalised network on torch's
intra-op threads: ``docs/usage.md``).

Each constant below names the benchmark record (``docs/bench/<name>.json``, on ``docs/benchmarks.md``) that
measured its value against another in one alternating run (``python -m sb3_cheetah.bench --variants fast
fast:NAME=VALUE``); the records' own numbers are on that page, not here.
"""

from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path

TWO_THREADS_FROM = 256
"""From this many samples per environment step (batch size × gradient steps) torch's two threads run an update
that the C++ update's own threads do not (batches from :data:`OWN_THREADS_BELOW`, the Python or SB3's update).
``threads-two-from``: at batch 256 two of torch's threads against one (``fast:TWO_THREADS_FROM=100000``) pay. They
pay already at 128 samples (``threads-own-below``, ``threads-two-from``: ``fast:TWO_THREADS_FROM=128``), but below
256 the C++ update's own threads take those sizes on the very floats of one thread, while torch's would change a
layer-normalised network's numbers where the C++ update is missing (no compiler): so 256."""
OWN_THREADS_BELOW = 256
"""Below this batch size the C++ update runs on two threads of its own (each product whole on one, torch on one).
``threads-two-from``: at batch 128 they beat one thread and torch's two (``fast:OWN_THREADS_BELOW=1000`` against
``fast``, which took one thread at 128 when this was 128); at batch 256 they stall on each other and fall back to
one, where torch's two are faster. ``threads-own-below``: at batches 32 (× 4) and 64 (× 2) they run as fast as
torch's two (``fast:OWN_THREADS_BELOW=1,TWO_THREADS_FROM=1``) and faster than one (``fast-1t``), on the floats of
one thread (torch's two change a layer-normalised network's)."""
RECHOOSE_EVERY = 5_000
"""Updates between two choices of the thread count (other programs start and end meanwhile).
``threads-load-arrives``: two busy programs start during a run; against never choosing again
(``fast:RECHOOSE_EVERY=1000000000``)."""
LOAD_LOOKS, LOAD_INTERVAL = 10, 1e-3
"""The load of other programs: the least of this many looks at ``procs_running``, this many seconds apart, so that
a program passing through, or one of this run's own threads between the two reads of a look, is not read as load
(10 ms every :data:`RECHOOSE_EVERY` updates). ``against-48c5170-long``: with one look, the idle machine's batch-256
run took one thread in a round, and that round was the slowest; with ten, no record has a round that did.
``threads-two-from``: over fewer rounds one look (``fast:LOAD_LOOKS=1``) had chosen as ten did."""
CPP_TIMING = {
    "yield_after_us": 50,  # a thread spinning on the other yields after this long
    "stall_after_us": 1_000,  # a wait this long is a stall: the other thread was not running (a busy CPU)
    "sleep_after_us": 2_000,  # the helper thread with no work sleeps after spinning this long (an update comes
    # every environment step)
    "stalls_to_give_up": 64,  # this many stalls within
    "stall_window": 256,  # this many updates: the C++ update goes back to one thread
}
"""How the C++ update's two threads wait on each other (passed to it at construction, in this order).
``threads-cpp-wait-paper``: at the paper's one update of batch 32 per environment step (the helper waits for
work between every two updates) a yield at once (``fast:yield_after_us=0``) and a helper that sleeps at once
(``fast:sleep_after_us=0``) are slower than these. ``threads-cpp-wait``, ``threads-cpp-idle``: at the default's
four updates a step they measured no different, nor did a yield after 1 ms or a helper spinning 0.1 or 20 ms;
a stall at 100 µs (``fast:stall_after_us=100``) gave up the second thread in every round, 1 ms in none.
``threads-load-arrives``: two busy programs start during the run; against never giving up
(``fast:stalls_to_give_up=100000``). ``threads-stall-window-idle``: on an idle machine at the default, counting
the stalls over the whole run instead of within a window (``fast:stall_window=100000``) gave up the second
thread in every round and was slower; the window of 256 kept it in most."""
CONSTANTS = ("TWO_THREADS_FROM", "OWN_THREADS_BELOW", "RECHOOSE_EVERY", "LOAD_LOOKS", "LOAD_INTERVAL", *CPP_TIMING)
"""Every constant above by name: ``python -m sb3_cheetah.bench --variants fast fast:NAME=VALUE`` measures a value
against another (:func:`set_constants`)."""


def check_constants(values: dict[str, float]) -> None:
    """:raises ValueError: ``NAME=value: what is allowed``, where a name is not one of :data:`CONSTANTS` or its
    value out of range (the C++ update's times and counts >= 0, the others > 0)."""
    for name, value in values.items():
        if name not in CONSTANTS:
            raise ValueError(f"{name}={value}: not a thread constant; one of {', '.join(CONSTANTS)}")
        if not (value >= 0 if name in CPP_TIMING else value > 0):
            raise ValueError(f"{name}={value}: must be {'>= 0' if name in CPP_TIMING else '> 0'}")


def set_constants(values: dict[str, float]) -> None:
    """Set constants of :data:`CONSTANTS` by name for the models built afterwards in this process (a benchmark's
    variant; the library never calls it). :raises ValueError: as :func:`check_constants`"""
    check_constants(values)
    for name, value in values.items():
        if name in CPP_TIMING:
            CPP_TIMING[name] = int(value)
        else:
            globals()[name] = type(globals()[name])(value)


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity mask, e.g. under ``taskset`` or a container's cpuset)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def own_running() -> int:
    """This process's threads that are running or runnable now (state R in ``/proc/self/task/*/stat``)."""
    count = 0
    for stat in Path("/proc/self/task").glob("*/stat"):
        with contextlib.suppress(OSError):  # a thread that ended meanwhile
            count += stat.read_text().rsplit(")", 1)[1].split()[0] == "R"
    return count


def load_of_others() -> float:
    """Threads of other programs running or runnable now: the kernel's count (``procs_running`` in /proc/stat)
    less this process's own (counted before and after, the larger: one of them may fall asleep between the
    reads), the least of :data:`LOAD_LOOKS` looks. Unlike the load average, which follows a minute behind, it sees
    the load of this moment; a busy program shows in every look, a passing one not in all. Where /proc is
    missing: the 1-minute load average less one thread (this one)."""
    if not Path("/proc/stat").exists():
        return max((os.getloadavg()[0] if hasattr(os, "getloadavg") else 0.0) - 1.0, 0.0)
    least = float("inf")
    for i in range(LOAD_LOOKS):
        if i:
            time.sleep(LOAD_INTERVAL)
        own_before = own_running()
        lines = Path("/proc/stat").read_text().splitlines()
        running = next(int(line.split()[1]) for line in lines if line.startswith("procs_running"))
        least = min(least, max(running - max(own_before, own_running()), 0))
    return float(least)


def default_threads(samples_per_step: int, own_threads: bool = False) -> int:
    """One thread, or two when they pay (the C++ update's own, or torch's for an environment step's updates of at
    least :data:`TWO_THREADS_FROM` samples) and two usable CPUs are idle.

    :param samples_per_step: batch size × gradient steps per environment step
    :param own_threads: whether the C++ update runs on threads of its own (its second thread pays wherever it
        does)
    """
    wanted = 2 if own_threads or samples_per_step >= TWO_THREADS_FROM else 1
    idle = usable_cpus() - load_of_others()
    return max(1, min(wanted, usable_cpus(), int(idle + 0.5)))
