"""One thread count for every parallel runtime the package touches: torch, numba and BLAS.

The objective's tensors are small, so extra threads mostly add synchronization; on a shared
2-core machine, torch at its default thread count next to one other busy process ran an
optimization 18x slower per iteration. The thread count also changes floating-point reduction
order, and the optimizer amplifies round-off, so it is part of a run's input: set it once, before
any work starts, and record it with the results.
"""

from __future__ import annotations

import os
import sys

#: Environment variables read by OpenMP (torch's intra-op pool too), MKL and OpenBLAS when they
#: start; set for child processes and for runtimes that start after the call.
#: ``NUMBA_NUM_THREADS`` is set only while numba is not loaded: numba refuses a change of it once
#: its pool runs, and ``numba.set_num_threads`` does the job then.
THREAD_ENV = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")

_limits = None  # the threadpoolctl limiter, kept alive for the process's lifetime


def pin_threads(n: int) -> None:
    """Pin ``n`` threads in torch, numba and BLAS without importing any of them.

    A runtime already loaded is set directly; one not loaded yet gets the environment it reads
    when it starts (torch's intra-op pool reads ``OMP_NUM_THREADS``, numba ``NUMBA_NUM_THREADS``
    and ``NUMBA_THREADING_LAYER``). The command line calls this before any work, so a request
    refused on its size estimate (:mod:`layoutopt.limits`) does not first pay seconds of torch
    import.

    Parameters
    ----------
    n : int
        At least 1.
    """
    global _limits
    if int(n) != n or n < 1:
        raise ValueError(f"thread count must be a positive integer, got {n!r}")
    n = int(n)
    for var in THREAD_ENV:
        os.environ[var] = str(n)
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(n)
    if "numba" in sys.modules:
        numba = sys.modules["numba"]
        # The solver's kernels run their patches in parallel (energy/_solver_kernels.py); the
        # pool only needs a layer that is always there (numba's default search probes TBB first
        # and warns about an old one). Without effect once the pool runs.
        numba.config.THREADING_LAYER = "workqueue"
        numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))
    else:
        os.environ["NUMBA_NUM_THREADS"] = str(n)
        os.environ["NUMBA_THREADING_LAYER"] = "workqueue"
    if "numpy" in sys.modules:  # BLAS is loaded: the environment comes too late for it
        from threadpoolctl import threadpool_limits

        _limits = threadpool_limits(limits=n)


def set_threads(n: int) -> dict[str, int]:
    """Use ``n`` threads in torch (intra-op), numba and the BLAS libraries of numpy/scipy.

    :func:`pin_threads`, then the thread count each runtime reports.

    Parameters
    ----------
    n : int
        At least 1.

    Returns
    -------
    dict
        The thread count each runtime reports afterwards: ``torch``, ``numba``, ``blas``.

    Examples
    --------
    >>> set_threads(1)
    {'torch': 1, 'numba': 1, 'blas': 1}
    """
    import numba
    import numpy  # noqa: F401  (loads BLAS, so that pin_threads limits it)
    import torch
    from threadpoolctl import threadpool_info

    pin_threads(n)
    blas = [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]
    return {
        "torch": torch.get_num_threads(),
        "numba": numba.get_num_threads(),
        "blas": max(blas) if blas else int(n),
    }
