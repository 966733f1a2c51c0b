"""jaxtex: a differentiable multiscale simulator of woven fabrics for composite forming.

The chain: yarn properties and weave (:mod:`jaxtex.fabric`) -> periodic unit cell of
beam yarns in frictional contact (:mod:`jaxtex.unitcell`) -> homogenised sheet
stiffness -> triangle-mesh sheet in 3-D (:mod:`jaxtex.sheet`) with moulds
(:mod:`jaxtex.mold`) -> solvers (:mod:`jaxtex.solve`) -> wrinkle metrics
(:mod:`jaxtex.metrics`).

All solvers run in float64: x64 is enabled here, once, at import of the package, and so
is JAX's persistent compilation cache (:mod:`jaxtex.compile_cache`; ``JAXTEX_CACHE_DIR``
sets the directory, ``JAXTEX_CACHE_DIR=off`` disables it).
Units inside the code are SI; conversions live in :mod:`jaxtex.units`.

XLA's C++ error log is off unless ``TF_CPP_MIN_LOG_LEVEL`` is set (or jax was imported
first): with the persistent cache, JAX 0.10.1 on a CPU whose LLVM target has the tuning
attributes ``+prefer-no-gather`` / ``+prefer-no-scatter`` logs a false "machine type
doesn't match ... SIGILL" error for every executable it loads (jax-ml/jax#38445,
openxla/xla#44565: tuning attributes checked as ISA features). The executables load and
run (``benchmarks/bench_memory_maps.py``: a 2.4-2.9 s compile loads in 0.8-1.1 s); a
drape gap diagnosis printed thousands of those lines. ``TF_CPP_MIN_LOG_LEVEL=0`` brings
the log back.
"""

import os
import sys

if "jax" not in sys.modules:  # read once, when jaxlib loads
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

from jaxtex import compile_cache as _compile_cache  # noqa: E402

_compile_cache.setup()

from jaxtex.errors import JaxtexError  # noqa: E402


def memory_maps() -> int | None:
    """The number of memory mappings of this process (Linux ``/proc/self/maps``), None
    where there is no such file."""
    try:
        with open("/proc/self/maps", "rb") as fh:
            return sum(1 for _ in fh)
    except OSError:
        return None


def release_compiled() -> None:
    """Drop every compiled executable this process holds (JAX's jit caches and
    jaxtex's loaded kernels; the next call of a function compiles it again, or loads it
    from the persistent cache). Why: each XLA:CPU executable keeps a few memory mappings,
    and a process that compiles thousands of them (the test suite: 64,025 mappings after
    about 560 tests) reaches Linux's ``vm.max_map_count`` (65,530 by default), where the next
    compilation dies with a segmentation fault inside XLA. Long scripts that build many
    meshes can call it between them, when :func:`memory_maps` is high."""
    import gc

    from jaxtex import kernel_cache

    kernel_cache.clear()
    jax.clear_caches()
    gc.collect()


__all__ = ["JaxtexError", "memory_maps", "release_compiled"]
__version__ = "0.1.0"
