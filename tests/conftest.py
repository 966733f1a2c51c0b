"""Shared test settings: float64 everywhere (enabled by importing jaxtex), and the
compiled executables released between test modules once the process holds many memory
mappings."""

import jax
import pytest

import jaxtex

# Linux's vm.max_map_count is 65,530 by default; each compiled executable keeps a few
# mappings. The suite held 64,025 after ~560 tests, 20 s before the next compilation
# died with a segmentation fault inside XLA (three times, tests/test_unitcell_physics.py;
# before, three aborts at the same place while writing the persistent cache). Releasing only when
# needed keeps the executables that later modules share.
MAX_MAPS = 30_000


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_when_maps_run_high():
    yield
    n = jaxtex.memory_maps()
    if n is not None and n > MAX_MAPS:
        jaxtex.release_compiled()

# The main test process compiles without JAX's persistent cache. Why: in the full suite
# (three runs this session, loaded and quiet) JAX 0.10.1 aborted the process while
# serialising one executable for that cache (compilation_cache.put_executable_and_time,
# in tests/test_unitcell_physics.py after ~600 tests); the same tests pass in smaller
# runs, with the cache on and every executable written. Subprocesses that tests start
# (workers, the cache tests) keep their own cache.
jax.config.update("jax_compilation_cache_dir", None)
