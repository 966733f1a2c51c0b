"""JAX persistent compilation cache for jaxtex, set up once at package import.

The jitted kernels of a drape (energy, gradient, element Hessians, contact) take seconds
to compile on a CPU; with the cache, a second process with the same shapes loads the
compiled executables from disk instead (tracing and lowering still run).

Directory, first match wins:

1. ``JAXTEX_CACHE_DIR``: a path; ``off`` (or ``0``, ``false``, ``no``, ``none``, or
   the empty string) disables the cache;
2. a directory already configured for JAX (``JAX_COMPILATION_CACHE_DIR`` or
   ``jax.config.update("jax_compilation_cache_dir", ...)`` before ``import jaxtex``);
3. ``$XDG_CACHE_HOME/jaxtex/jax``, else ``~/.cache/jaxtex/jax``.

Every computation is written, whatever its compile time (:data:`MIN_COMPILE_TIME_S`) and
size. Measured on the seed drape's start-up (10 mm, 2-core CPU, load ~3.5; compile time of
a second process with the cache filled by a first, two repeats): no cache 23.8 / 25.4 s,
JAX's default 1 s threshold 13.3 / 10.6 s, 0.1 s 6.6 / 9.0 s, 0 s 5.8 / 6.1 s. With 0 the
entries do not depend on the machine's load (101 entries, ~1 MB, for that start-up); the
eager ops' executables (10-40 ms to compile, a few KB each) load faster than they
compile. What is left in a warm process is tracing and lowering (about 3.4 s and 2.0 s of
the 6 s), which no persistent cache can skip. The
``JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS`` / ``JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES``
environment variables, when set, win. JAX does not evict entries (its LRU eviction needs
``jax_compilation_cache_max_size`` and the ``filelock`` package); delete the directory to
reclaim the space.

JAX does not cache computations with host callbacks (``jax.pure_callback``,
``jax.debug.print``): those recompile in every process.

A directory that cannot be created or written is not an error: the cache stays off and
one warning is issued. The cache directory holds executable code that JAX loads and
runs; like JAX's own, it must not be writable by other users (it is created ``0o700``).
"""

from __future__ import annotations

import os
import tempfile
import warnings

import jax

#: seconds; computations compiling faster than this are not written to the cache
MIN_COMPILE_TIME_S = 0.0

_OFF = {"", "off", "0", "false", "no", "none"}

#: the directory in use after :func:`setup` (None: cache off)
cache_dir: str | None = None


def default_dir() -> str:
    """``$XDG_CACHE_HOME/jaxtex/jax``, else ``~/.cache/jaxtex/jax``."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "jaxtex", "jax")


def resolve_dir(environ=None) -> str | None:
    """The cache directory the environment asks for, or None when disabled."""
    env = os.environ if environ is None else environ
    if "JAXTEX_CACHE_DIR" in env:
        value = env["JAXTEX_CACHE_DIR"].strip()
        if value.lower() in _OFF:
            return None
        return os.path.abspath(os.path.expanduser(value))
    configured = jax.config.jax_compilation_cache_dir
    if configured:
        return configured
    return default_dir()


def _writable(path: str) -> bool:
    try:
        os.makedirs(path, mode=0o700, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".jaxtex-probe-"):
            pass
    except OSError:
        return False
    return True


def setup(environ=None) -> str | None:
    """Point JAX's persistent compilation cache at :func:`resolve_dir` (once, before any
    compilation). Returns the directory, or None when the cache is off. Never raises for
    an unusable directory: warns once and leaves the cache off."""
    global cache_dir
    env = os.environ if environ is None else environ
    path = resolve_dir(env)
    if path is None:
        # disabled: also drop a directory JAX may have picked up from its own env var
        jax.config.update("jax_compilation_cache_dir", None)
        cache_dir = None
        return None
    if not _writable(path):
        warnings.warn(f"jaxtex: compilation cache directory {path!r} is not writable; "
                      "compiling without a persistent cache (set JAXTEX_CACHE_DIR to "
                      "another directory, or to 'off')", RuntimeWarning, stacklevel=2)
        jax.config.update("jax_compilation_cache_dir", None)
        cache_dir = None
        return None
    jax.config.update("jax_compilation_cache_dir", path)
    if "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS" not in env:
        jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_TIME_S)
    if "JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES" not in env:
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)
    cache_dir = path
    return path
