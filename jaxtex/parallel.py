"""Single-threaded worker processes (the environment of a worker, a process map) and
thread-count-independent results in a multi-threaded process (:func:`deterministic_blas`).

Independent drapes are faster as one single-threaded process per core than as one
process on all cores (each solve is a chain of small sparse factorisations). A worker
sets :data:`SINGLE_THREAD_ENV` before JAX starts its backend, so nothing here imports JAX
at module level. The sweep runner (``optimize/sweep.py``) and the drape gap diagnosis
(:meth:`jaxtex.gap.drape.DrapeModel.prefetch`) use it.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator

#: environment of a worker: XLA's CPU backend and the BLAS/OpenMP libraries on one thread
SINGLE_THREAD_ENV = {
    "XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1",
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}


def single_threaded() -> dict:
    """Set :data:`SINGLE_THREAD_ENV` in this process (effective while JAX's backend has
    not started; a worker's initializer and every task call it) and limit the IPC
    Toolkit's TBB pool (self-contact: broad phase, CCD, barrier assembly) to one thread.
    Returns the XLA flags."""
    for k, v in SINGLE_THREAD_ENV.items():
        os.environ[k] = v
    # numpy's OpenBLAS read its environment when this package imported JAX (and numpy)
    deterministic_blas()
    try:
        import ipctk
    except ImportError:
        pass
    else:
        ipctk.set_num_threads(1)
    return {"XLA_FLAGS": os.environ["XLA_FLAGS"]}


def deterministic_blas():
    """Limit numpy's and scipy's BLAS/LAPACK (OpenBLAS; scipy's also serves JAX's CPU
    linear algebra, such as the unit cell's cell problems) to one thread in this process,
    for the rest of its life (``threadpoolctl``). Why: a multi-threaded OpenBLAS blocks its
    sums by the thread count, so the homogenised A, D and shear law came out different at
    round-off (A by 7e-13 N/m on sample F) on 2 threads than in a single-threaded worker,
    and a drape, chaotic in its fold path, then took another path. JAX's own CPU kernels
    and CHOLMOD (cvxopt's OpenBLAS, one thread already) do not depend on it; the drape
    solve calls BLAS only for vector products and small dense blocks. The CLI calls
    it on start. Returns the limiter (``restore_original_limits()`` undoes it)."""
    import numpy  # noqa: F401  (threadpoolctl limits the libraries loaded so far)
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_limits

    return threadpool_limits(1, user_api="blas")


def process_map(fn: Callable, tasks: Iterable[tuple], workers: int) -> Iterator:
    """``fn(*task)`` of every task, in task order, on ``workers`` spawned single-threaded
    processes (``fn`` a module-level function, tasks and results picklable)."""
    import concurrent.futures as cf
    import multiprocessing as mp

    tasks = list(tasks)
    with cf.ProcessPoolExecutor(max_workers=max(1, min(workers, len(tasks))),
                                mp_context=mp.get_context("spawn"),
                                initializer=single_threaded) as pool:
        futures = [pool.submit(fn, *t) for t in tasks]
        for f in futures:
            yield f.result()
