"""Traced solver kernels kept between processes (``jax.export``), so that a second run of
the same drape skips JAX's tracing and lowering as well as XLA's compilation.

JAX's persistent compilation cache (:mod:`jaxtex.compile_cache`) stores compiled
executables but still traces and lowers every jitted function in every process: on the
seed drape that is ~5 s of a 6 s start. :func:`kernel` wraps a hot, pure solver kernel
(``equinox.filter_jit`` semantics: array leaves are traced, everything else is static)
so that its traced and lowered form (a serialised :class:`jax.export.Exported`) is written
next to the compilation cache, keyed by

* the kernel's qualified name and a hash of jaxtex's own source files (any code change
  invalidates every entry), the versions of jax, jaxlib and equinox;
* the arguments, walked field by field: arrays by shape and dtype, jaxtex's own
  module-level functions by their qualified names, modules and containers by their
  fields, scalars and strings by value. A closure, a lambda, a function defined outside
  jaxtex or an object of any other kind makes the call uncacheable (the plain jit path):
  the key could not tell two of them apart;
* the shapes and dtypes of the array leaves.

A call with traced arguments (under ``jax.grad``/``vmap``/``jit``), or with the cache off
(``JAXTEX_CACHE_DIR=off``), is the plain ``equinox.filter_jit`` call.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import os
import types

import equinox as eqx
import jax
import numpy as np

_SOURCE_HASH: str | None = None
_LOADED: dict[str, object] = {}


def _source_hash() -> str:
    """sha256 over jaxtex's .py files and the versions of what traces them."""
    global _SOURCE_HASH
    if _SOURCE_HASH is None:
        import jaxlib

        h = hashlib.sha256(f"{jax.__version__}|{jaxlib.__version__}|{eqx.__version__}".encode())
        root = os.path.dirname(os.path.abspath(__file__))
        for dirpath, dirnames, filenames in sorted(os.walk(root)):
            dirnames.sort()
            for name in sorted(filenames):
                if name.endswith(".py"):
                    with open(os.path.join(dirpath, name), "rb") as fh:
                        h.update(name.encode() + fh.read())
        _SOURCE_HASH = h.hexdigest()
    return _SOURCE_HASH


class _Uncacheable(Exception):
    """A static argument whose behaviour the key cannot capture (a closure, a lambda, a
    function outside jaxtex, an object of unknown kind): use the plain jit path."""


def _describe(obj, out: list) -> None:
    """Append a stable description of ``obj`` (arrays by shape and dtype) to ``out``;
    raise :class:`_Uncacheable` for what it cannot describe safely."""
    if isinstance(obj, (jax.Array, np.ndarray)):
        out.append(f"A{tuple(obj.shape)}{np.dtype(obj.dtype).str}")
    elif isinstance(obj, types.FunctionType):
        # only jaxtex's own module-level functions: their code is in the source hash;
        # a closure or a user function could change behind the same name
        if (obj.__closure__ or "<" in obj.__qualname__
                or not (obj.__module__ or "").startswith("jaxtex.")):
            raise _Uncacheable(obj)
        out.append(f"F{obj.__module__}.{obj.__qualname__}")
    elif isinstance(obj, (list, tuple)):
        out.append(f"{type(obj).__name__}[")
        for v in obj:
            _describe(v, out)
        out.append("]")
    elif isinstance(obj, dict):
        out.append("dict{")
        for k in sorted(obj, key=repr):
            out.append(repr(k))
            _describe(obj[k], out)
        out.append("}")
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out.append(f"D{type(obj).__module__}.{type(obj).__qualname__}(")
        for f in dataclasses.fields(obj):
            out.append(f.name + "=")
            _describe(getattr(obj, f.name), out)
        out.append(")")
    elif obj is None or isinstance(obj, (bool, int, float, complex, str)):
        out.append(f"{type(obj).__name__}:{obj!r}")
    else:
        raise _Uncacheable(obj)


_KEYS: dict = {}


def clear() -> None:
    """Forget the kernels loaded in this process (the files stay): with
    :func:`jax.clear_caches`, what lets a long process release its compiled executables
    (:func:`jaxtex.release_compiled`)."""
    _LOADED.clear()
    _KEYS.clear()


def _key(name: str, call_args, leaves, treedef, static) -> str | None:
    """The cache key of a call (None: uncacheable). Describing the arguments walks every
    pytree node (milliseconds for a drape's problem), so the result is memoised on what
    it depends on: the static leaves (with their types: 1, 1.0 and True are equal in
    Python but not to a trace) and the arrays' shapes and dtypes."""
    s_leaves, s_def = jax.tree_util.tree_flatten(static)
    try:
        memo = (name, treedef, s_def, tuple((type(v), v) for v in s_leaves),
                tuple((np.shape(v), np.dtype(v.dtype).str) for v in leaves))
        hash(memo)
    except TypeError:  # an unhashable static leaf: describe every call
        memo = None
    if memo is not None and memo in _KEYS:
        return _KEYS[memo]
    desc: list = [name, _source_hash()]
    try:
        _describe(call_args, desc)
        key = hashlib.sha256("\x00".join(desc).encode()).hexdigest()
    except _Uncacheable:
        key = None
    if memo is not None:
        _KEYS[memo] = key
    return key


def _dir() -> str | None:
    from jaxtex import compile_cache

    return None if compile_cache.cache_dir is None else os.path.join(compile_cache.cache_dir,
                                                                     "kernels")


def kernel(fn):
    """``equinox.filter_jit(fn)`` whose trace is exported to disk (module docstring).

    ``kernel(fn).bind(free, *args, **kwargs)`` fixes every argument but the positional
    ones numbered in ``free`` (each an array): it returns ``g(*new_free_values)``, the
    kernel on those values and the fixed rest, with the partition, flattening and keying
    of the arguments done once instead of at every call (a Newton solve's energy and
    gradient: about 5 ms of Python per call on a drape's problem). The fixed arguments
    must not be changed in place while ``g`` is used; a free value of another shape or
    dtype than the one bound takes the full path."""
    jitted = eqx.filter_jit(fn)
    name = f"{fn.__module__}.{fn.__qualname__}"

    def resolve(args, kwargs):
        """(the compiled callable of the array leaves, or None for the plain jit path;
        the array leaves of (args, kwargs) in tree order)."""
        folder = _dir()
        dyn, static = eqx.partition((args, kwargs), eqx.is_array)
        leaves, treedef = jax.tree_util.tree_flatten(dyn)
        if folder is None or any(isinstance(v, jax.core.Tracer) for v in leaves):
            return None, leaves
        key = _key(name, (args, kwargs), leaves, treedef, static)
        if key is None:
            return None, leaves
        f = _LOADED.get(key)
        if f is None:
            path = os.path.join(folder, key + ".jaxexport")

            def flat(*xs):
                a, k = eqx.combine(jax.tree_util.tree_unflatten(treedef, list(xs)), static)
                return fn(*a, **k)

            exp = None
            if os.path.exists(path):
                try:
                    with open(path, "rb") as fh:
                        exp = jax.export.deserialize(bytearray(fh.read()))
                except Exception:  # noqa: BLE001 - a damaged entry is rebuilt
                    exp = None
            if exp is None:
                specs = [jax.ShapeDtypeStruct(np.shape(v), v.dtype) for v in leaves]
                exp = jax.export.export(jax.jit(flat))(*specs)
                try:
                    os.makedirs(folder, mode=0o700, exist_ok=True)
                    tmp = f"{path}.{os.getpid()}.tmp"
                    with open(tmp, "wb") as fh:
                        fh.write(exp.serialize())
                    os.replace(tmp, path)
                except (OSError, ImportError):
                    pass  # read-only cache or no flatbuffers: this process only
            f = jax.jit(exp.call)
            _LOADED[key] = f
        return f, leaves

    @functools.wraps(fn)
    def call(*args, **kwargs):
        f, leaves = resolve(args, kwargs)
        return jitted(*args, **kwargs) if f is None else f(*leaves)

    def bind(free, *args, **kwargs):
        free = tuple(int(i) for i in free)
        for i in free:
            if not eqx.is_array(args[i]):
                raise TypeError(f"{name}.bind: argument {i} is free but not an array")

        def full(xs):
            a = list(args)
            for i, v in zip(free, xs, strict=True):
                a[i] = v
            return call(*a, **kwargs)

        f, leaves = resolve(args, kwargs)
        if f is None:
            return lambda *xs: full(xs)
        # leaf index of each free argument: the leaves of (args, kwargs) are those of
        # args[0], args[1], ... in order, then the keyword arguments'
        counts = [sum(1 for v in jax.tree_util.tree_leaves(a) if eqx.is_array(v))
                  for a in args]
        pos = [sum(counts[:i]) for i in free]
        want = [(np.shape(args[i]), np.dtype(args[i].dtype)) for i in free]

        def bound(*xs):
            flat = list(leaves)
            for p, v, (shape, dt) in zip(pos, xs, want, strict=True):
                if (isinstance(v, jax.core.Tracer) or np.shape(v) != shape
                        or getattr(v, "dtype", None) != dt):
                    return full(xs)
                flat[p] = v
            return f(*flat)

        return bound

    call.plain = jitted
    call.bind = bind
    return call
