"""Shared test settings: float64 everywhere (enabled by importing jaxtex)."""

import jax

import jaxtex  # noqa: F401  (enables x64)

# The main test process compiles without JAX's persistent cache. Why: in the full suite
# (three runs this session, loaded and quiet) JAX 0.10.1 aborted the process while
# serialising one executable for that cache (compilation_cache.put_executable_and_time,
# in tests/test_unitcell_physics.py after ~600 tests); the same tests pass in smaller
# runs, with the cache on and every executable written. Subprocesses that tests start
# (workers, the cache tests) keep their own cache.
jax.config.update("jax_compilation_cache_dir", None)
