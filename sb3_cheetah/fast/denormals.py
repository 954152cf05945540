"""Flush denormal floats to zero in every thread torch computes in."""

from __future__ import annotations

import torch as th

from sb3_cheetah.private import GOMP_BODY, gomp_parallel


def flush_denormals() -> bool:
    """Flush denormal floats to zero in this thread and in each of torch's OpenMP worker threads.

    Denormals (tiny Adam moments, converged Polyak differences) make the elementwise ops of an update several times
    slower (``docs/benchmarks.md``). ``torch.set_flush_denormal`` only sets the calling thread's FPU mode; worker
    threads copy it when they are created, so if torch ran parallel work before this call (another model trained
    first, a notebook) the workers would keep denormals. So this also runs one OpenMP parallel region whose body
    sets the mode on each worker, through the GNU OpenMP runtime torch's wheels ship (only if that library is
    already loaded; other runtimes are left alone).

    :return: whether every thread is covered (False: only the calling thread)
    """
    th.set_flush_denormal(True)
    threads = th.get_num_threads()
    if threads <= 1:
        return True
    parallel = gomp_parallel()
    if parallel is None:
        return False

    def set_in_this_thread(_: int | None) -> None:
        th.set_flush_denormal(True)

    body = GOMP_BODY(set_in_this_thread)
    parallel(body, None, threads, 0)  # runs the body once on each thread of the team, then joins
    return True
