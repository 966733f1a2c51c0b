"""Results independent of the thread count: the unit cell's homogenised stiffness in a
multi-threaded process (with jaxtex.parallel.deterministic_blas, as the CLI runs) is the
one a single-threaded worker computes, bit for bit."""

import os
import subprocess
import sys

_SCRIPT = """
import sys, hashlib
if sys.argv[1] == "det":
    from jaxtex.parallel import deterministic_blas
    deterministic_blas()
import numpy as np
from jaxtex.fabric import preset
from jaxtex.unitcell import homogenize
h = homogenize(preset("F"))
print(hashlib.sha1(np.asarray(h.A).tobytes() + np.asarray(h.D).tobytes()).hexdigest())
"""


def _digest(mode: str, env: dict) -> str:
    out = subprocess.run([sys.executable, "-c", _SCRIPT, mode], env=env, check=True,
                         capture_output=True, text=True)
    return out.stdout.strip().splitlines()[-1]


def test_homogenised_stiffness_does_not_depend_on_the_blas_thread_count():
    # a multi-threaded OpenBLAS (scipy's, behind JAX's CPU LAPACK) blocks its sums by
    # the thread count: on 2 threads sample F's A differed by 7e-13 N/m from a worker's
    base = {k: v for k, v in os.environ.items()
            if k not in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    many = dict(base, OPENBLAS_NUM_THREADS=str(max(2, os.cpu_count() or 2)))
    one = dict(base, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    assert _digest("det", many) == _digest("plain", one)


def test_single_threaded_limits_every_loaded_blas():
    from threadpoolctl import threadpool_info

    from jaxtex.parallel import deterministic_blas

    limiter = deterministic_blas()
    try:
        blas = [i for i in threadpool_info() if i["user_api"] == "blas"]
        assert blas and all(i["num_threads"] == 1 for i in blas)
    finally:
        limiter.restore_original_limits()
