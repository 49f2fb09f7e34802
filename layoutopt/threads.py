"""One thread count for every parallel runtime the package touches: torch, numba and BLAS.

The objective's tensors are small, so extra threads mostly add synchronization; on a shared
2-core machine, torch at its default thread count next to one other busy process ran an
optimization 18x slower per iteration. The thread count also changes floating-point reduction
order, and the optimizer amplifies round-off, so it is part of a run's input: set it once, before
any work starts, and record it with the results.
"""

from __future__ import annotations

import os

#: Environment variables read by OpenMP, MKL and OpenBLAS when they start; set for child
#: processes (and for runtimes that start after this call). ``NUMBA_NUM_THREADS`` is left alone:
#: numba refuses a change of it once its pool runs, and ``numba.set_num_threads`` does the job.
THREAD_ENV = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")

_limits = None  # the threadpoolctl limiter, kept alive for the process's lifetime


def set_threads(n: int) -> dict[str, int]:
    """Use ``n`` threads in torch (intra-op), numba and the BLAS libraries of numpy/scipy.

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
    global _limits
    if int(n) != n or n < 1:
        raise ValueError(f"thread count must be a positive integer, got {n!r}")
    n = int(n)
    for var in THREAD_ENV:
        os.environ[var] = str(n)
    import numba
    import torch
    from threadpoolctl import threadpool_info, threadpool_limits

    torch.set_num_threads(n)
    # The kernels are serial; numba's pool only needs a layer that is always there (its default
    # search probes TBB first and warns about an old one). Without effect once the pool runs.
    numba.config.THREADING_LAYER = "workqueue"
    numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))
    _limits = threadpool_limits(limits=n)
    blas = [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]
    return {
        "torch": torch.get_num_threads(),
        "numba": numba.get_num_threads(),
        "blas": max(blas) if blas else n,
    }
