"""The drape as a JAX function: ``jax.grad(lambda f: metric(drape_states(scene(f))))``.

:func:`drape_states` maps a :class:`~jaxtex.scenes.drape.DrapeScene` to the solved node
positions at its ``n_steps`` target loads, (n_steps, n, 3) in m. It is a
``jax.custom_vjp``:

* forward: the host solve (:func:`~jaxtex.scenes.drape.solve_drape`, sparse Cholesky
  Newton) through ``jax.pure_callback``, so it also runs under ``jax.jit``;
* backward: the one trajectory adjoint (:func:`~jaxtex.scenes.drape.scene_vjp`), again
  on the host, reusing the forward solve (kept in a small cache keyed by a token that
  travels as a residual; recomputed if it was evicted).

Cotangents reach every float leaf of the scene: the per-element material fields (and
from there the FabricSpec leaves through the unit cell's implicit gradient, when the
scene was built from a FabricSpec inside the differentiated function), every
:class:`~jaxtex.scenes.process.Process` field, the mould's dimensions and the
imperfection amplitude. The mesh's reference geometry, the imperfection shape and the
solver constants get zero cotangents (the adjoint holds them fixed).

``vmap``: a batch is solved sequentially (``vmap_method="sequential"``), one host solve
per batch element. Forward mode (``jax.jvp``/``jax.jacfwd``) is not defined for a
custom_vjp; a Jacobian of m outputs is ``jax.jacrev`` (m adjoint solves, each reusing
the one forward solve), which is the cheaper direction whenever m is smaller than the
number of parameters. A failed solve raises :class:`~jaxtex.errors.JaxtexError` (under
``jit`` wrapped in JAX's runtime error) rather than returning NaNs.
"""

from __future__ import annotations

import collections
import itertools
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from jaxtex._types import Array, Float
from jaxtex.errors import JaxtexError
from jaxtex.scenes.drape import DrapeOptions, DrapeResult, DrapeScene, scene_vjp, solve_drape

_CACHE: collections.OrderedDict[int, DrapeResult] = collections.OrderedDict()
_CACHE_SIZE = 8
_TOKENS = itertools.count(1)


class _Static:
    """Hashable-by-identity holder of the non-array inputs (tree structure, options)."""

    def __init__(self, treedef, options: DrapeOptions, out_shape):
        self.treedef, self.options, self.out_shape = treedef, options, out_shape

    def __hash__(self):
        return id(self)

    def __eq__(self, other):
        return self is other


def _rebuild(static: _Static, leaves) -> DrapeScene:
    return jax.tree_util.tree_unflatten(static.treedef, [jnp.asarray(v) for v in leaves])


def _solve(static: _Static, leaves) -> DrapeResult:
    scene = _rebuild(static, leaves)
    res = solve_drape(scene, static.options)
    if not res.completed:
        raise JaxtexError(f"{_FAILED} ({res.status}); no differentiable result")
    return res


_FAILED = "drape did not complete"


class one_line_errors:
    """Context manager: a failed solve inside :func:`drape_states` (which JAX may wrap in
    its own runtime error) leaves as one :class:`JaxtexError` line."""

    def __enter__(self):
        return self

    def __exit__(self, typ, exc, tb):
        if exc is None or isinstance(exc, JaxtexError) or _FAILED not in str(exc):
            return False
        line = next(ln for ln in str(exc).splitlines() if _FAILED in ln)
        raise JaxtexError(line[line.index(_FAILED):]) from None


def last_result() -> DrapeResult | None:
    """The most recent solve made through :func:`drape_states` (its diagnostics, timings,
    step statistics), or None."""
    return next(reversed(_CACHE.values())) if _CACHE else None


def _host_forward(static: _Static, *leaves):
    res = _solve(static, leaves)
    token = next(_TOKENS)
    _CACHE[token] = res
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return np.asarray(res.states[res.requested]), np.asarray(token, dtype=np.int64)


def _host_backward(static: _Static, token, ct, *leaves):
    res = _CACHE.get(int(token))
    if res is None:  # evicted: solve again (deterministic)
        res = _solve(static, leaves)
    g_leaves = jax.tree_util.tree_leaves(scene_vjp(res, np.asarray(ct)))
    out = []
    for v, ref in zip(g_leaves, leaves, strict=True):
        ref = np.asarray(ref)
        if jnp.issubdtype(ref.dtype, jnp.inexact):
            out.append(np.asarray(v, ref.dtype).reshape(ref.shape))
    return tuple(out)


def _forward(static: _Static, leaves):
    shapes = (jax.ShapeDtypeStruct(static.out_shape, jnp.float64),
              jax.ShapeDtypeStruct((), jnp.int64))
    return jax.pure_callback(partial(_host_forward, static), shapes, *leaves,
                             vmap_method="sequential")


@partial(jax.custom_vjp, nondiff_argnums=(0,))
def _drape(static: _Static, *leaves):
    return _forward(static, leaves)[0]


def _drape_fwd(static, *leaves):
    states, token = _forward(static, leaves)
    return states, (token, leaves)


def _drape_bwd(static, residuals, ct):
    token, leaves = residuals
    # under jit a constant leaf comes back as a weakly typed scalar (no .shape/.dtype)
    kinds = [(jnp.shape(v), jax.dtypes.result_type(v)) for v in leaves]
    shapes = tuple(jax.ShapeDtypeStruct(sh, dt) for sh, dt in kinds
                   if jnp.issubdtype(dt, jnp.inexact))
    cts = iter(jax.pure_callback(partial(_host_backward, static), shapes, token, ct, *leaves,
                                 vmap_method="sequential"))
    return tuple(next(cts) if jnp.issubdtype(dt, jnp.inexact)
                 else np.zeros(sh, dtype=jax.dtypes.float0) for sh, dt in kinds)


_drape.defvjp(_drape_fwd, _drape_bwd)


def drape_states(scene: DrapeScene, options: DrapeOptions | None = None
                 ) -> Float[Array, "k n 3"]:
    """Solved node positions (n_steps, n, 3) in m at the scene's target loads; a JAX
    function of the scene (module docstring). ``options``: host solver options
    (progress bar off by default here)."""
    if not isinstance(scene, DrapeScene):
        raise JaxtexError(f"drape_states needs a DrapeScene (jaxtex.scenes.drape_scene), "
                          f"got {type(scene).__name__}")
    options = options or DrapeOptions(progress=False)
    if not options.keep_lagged:
        raise JaxtexError("drape_states needs DrapeOptions(keep_lagged=True) for its adjoint")
    leaves, treedef = jax.tree_util.tree_flatten(scene)
    leaves = [jnp.asarray(v) for v in leaves]
    static = _Static(treedef, options, (scene.n_steps, scene.mesh.n_nodes, 3))
    return _drape(static, *leaves)
