"""Persistent compilation cache set-up at import (jaxtex.compile_cache): JAXTEX_CACHE_DIR
picks the directory or turns the cache off, an unwritable directory falls back to no
cache with one warning, and a jitted function compiled in one process is loaded from the
cache in the next (three short subprocesses)."""

import os
import subprocess
import sys

from jaxtex import compile_cache

_CHILD_ENV_DROP = ("JAX_COMPILATION_CACHE_DIR", "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS",
                   "JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "JAX_LOG_COMPILES",
                   "JAXTEX_CACHE_DIR", "TF_CPP_MIN_LOG_LEVEL")


def _run(code: str, **env) -> subprocess.CompletedProcess:
    e = {k: v for k, v in os.environ.items() if k not in _CHILD_ENV_DROP}
    e.update(JAX_PLATFORMS="cpu", **env)
    r = subprocess.run([sys.executable, "-c", code], env=e, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    return r


def test_resolve_dir_precedence(tmp_path):
    assert compile_cache.resolve_dir({"JAXTEX_CACHE_DIR": str(tmp_path)}) == str(tmp_path)
    for off in ("off", "OFF", "", " 0 ", "none"):
        assert compile_cache.resolve_dir({"JAXTEX_CACHE_DIR": off}) is None
    assert compile_cache._writable(str(tmp_path / "a" / "b"))
    assert not compile_cache._writable("/proc/jaxtex-no-such-dir")


def test_off_and_unwritable_dir_disable_the_cache():
    code = (
        "import warnings, jaxtex, jax\n"
        "print(jax.config.jax_compilation_cache_dir)\n"
        "from jaxtex import compile_cache as c\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always')\n"
        "    r = c.setup({'JAXTEX_CACHE_DIR': '/proc/jaxtex-no-such-dir'})\n"
        "print(r, jax.config.jax_compilation_cache_dir, len(w))\n"
    )
    out = _run(code, JAXTEX_CACHE_DIR="off").stdout.split("\n")
    assert out[0] == "None"
    assert out[1] == "None None 1"


def test_compiled_function_is_a_cache_hit_in_the_next_process(tmp_path):
    cache = tmp_path / "jcache"
    # the function compiles in ~10 ms: the env var (which wins over jaxtex's threshold)
    # makes sure it is written; jax_log_compiles logs cache hits as warnings
    code = (
        "import jaxtex, jax, jax.numpy as jnp\n"
        "print(jax.config.jax_compilation_cache_dir)\n"
        "jax.config.update('jax_log_compiles', True)\n"
        "f = jax.jit(lambda x: jnp.sin(x) @ jnp.cos(x).T + 1.0)\n"
        "print(float(f(jnp.arange(12.0).reshape(3, 4))[0, 0]))\n"
    )
    env = dict(JAXTEX_CACHE_DIR=str(cache), JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0")
    r1 = _run(code, **env)
    assert r1.stdout.split("\n")[0] == str(cache)
    files1 = {p.name for p in cache.iterdir() if "-cache" in p.name}
    assert any(name.startswith("jit__lambda") for name in files1), sorted(files1)
    r2 = _run(code, **env)
    files2 = {p.name for p in cache.iterdir() if "-cache" in p.name}
    assert files2 == files1  # nothing new compiled and written
    assert r2.stdout.split("\n")[1] == r1.stdout.split("\n")[1]
    assert "Persistent compilation cache hit for 'jit__lambda" in r2.stderr, r2.stderr
    # the false "machine type doesn't match" error that XLA logs for every loaded
    # executable on CPUs with +prefer-no-gather (jax-ml/jax#38445) is off by default
    assert "AOT result" not in r2.stderr, r2.stderr[:400]
    assert "Compile machine features" not in r2.stderr


def test_xla_error_log_default_respects_the_user():
    code = "import os, jaxtex; print(os.environ['TF_CPP_MIN_LOG_LEVEL'])"
    assert _run(code).stdout.strip() == "3"
    assert _run(code, TF_CPP_MIN_LOG_LEVEL="0").stdout.strip() == "0"
    # jax imported before jaxtex: jaxlib has read its level already (jax sets its own
    # default, 1), and jaxtex leaves it as it is
    code_after = "import os, jax, jaxtex; print(os.environ.get('TF_CPP_MIN_LOG_LEVEL'))"
    assert _run(code_after).stdout.strip() != "3"


def test_released_executables_give_their_memory_maps_back():
    """Each compiled executable keeps memory mappings (Linux's vm.max_map_count caps
    them): releasing the compiled functions returns them."""
    import jax
    import jax.numpy as jnp
    import pytest

    import jaxtex

    n0 = jaxtex.memory_maps()
    if n0 is None:
        pytest.skip("no /proc/self/maps here")
    fs = [jax.jit(lambda x, i=i: jnp.sin(x) * i + jnp.cos(x) ** 2) for i in range(150)]
    for f in fs:
        f(jnp.ones(7)).block_until_ready()
    n1 = jaxtex.memory_maps()
    assert n1 - n0 > 150  # at least one mapping per executable
    del fs, f
    jaxtex.release_compiled()
    assert jaxtex.memory_maps() < n0 + 0.2 * (n1 - n0)
