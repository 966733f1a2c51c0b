"""Element-structured energies: what the Newton solver and the adjoint assemble.

An energy is a sum of :class:`ElementTerm` s. Each term has a connectivity ``conn``
(t, k) of node indices and a pure per-element function::

    fn(x_local (k, 3), data_e, params, load) -> scalar (J)

vmapped over the ``t`` elements (``data`` is a pytree whose leaves have leading axis t;
``params`` and ``load`` are passed whole, unbatched, so per-element parameter fields are
gathered inside ``fn`` with an element index stored in ``data``). A nodal term
(contact, gravity, springs) is a term with ``conn = arange(n)[:, None]`` (k = 1): its
Hessian is 3x3 block diagonal.

Optionally ``psd_hessian(x_local, data_e, params, load) -> (3k, 3k)`` gives a positive
semi-definite element Hessian in closed form (node-major), used by the projected Newton
solver instead of the autodiff Hessian followed by an eigen-projection (which costs a
batched eigh per iteration), and ``hessian_fn`` (same signature) the exact element Hessian
(3k, 3k), node-major, in place of ``jax.hessian(fn)`` (e.g. by the chain rule through a
scalar strain measure: cheaper than forward-over-reverse of the whole energy; the PSD
projection, where it applies, then projects it). ``constant_hessian=True`` declares the
energy quadratic in x (bending, inertia): a Newton solve assembles its Hessian once per
call.

``params`` is the differentiable pytree (material, mould parameters, ...); ``load`` the
per-step load parameters (prescribed displacement, mould stroke, ...). Pass loads as JAX
arrays so a new value does not recompile. ``fn`` must be a module-level function (it is
part of the jit cache key by identity).

Dirichlet conditions: ``Problem.prescribed(load, x_prev) -> (n, 3)`` gives the values of the
DOFs selected by ``fixed_mask`` (n, 3) bool at load ``load``; when it is None the fixed
DOFs keep their initial values.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np


class ElementTerm(eqx.Module):
    """One element-structured energy term (see module docstring)."""

    conn: jnp.ndarray
    fn: Callable = eqx.field(static=True)
    data: Any = None
    project: bool = eqx.field(static=True, default=True)
    has_hessian: bool = eqx.field(static=True, default=True)
    name: str = eqx.field(static=True, default="term")
    psd_hessian: Callable | None = eqx.field(static=True, default=None)
    hessian_fn: Callable | None = eqx.field(static=True, default=None)
    constant_hessian: bool = eqx.field(static=True, default=False)

    def energies(self, x, params, load):
        """Per-element energies (t,)."""
        xl = x[self.conn]
        return jax.vmap(self.fn, in_axes=(0, 0, None, None))(xl, self.data, params, load)

    def energy(self, x, params, load):
        return jnp.sum(self.energies(x, params, load))


def nodal_term(fn: Callable, n_nodes: int, data=None, *, project: bool = True,
               nodes=None, name: str = "nodal", constant_hessian: bool = False) -> ElementTerm:
    """A term with one node per element: ``fn(x_i (1,3), data_i, params, load)``.

    ``nodes`` (m,) restricts it to a subset of nodes (default all n).
    """
    idx = np.arange(n_nodes) if nodes is None else np.asarray(nodes)
    return ElementTerm(conn=jnp.asarray(idx[:, None]), fn=fn, data=data, project=project,
                       name=name, constant_hessian=constant_hessian)


class Problem(eqx.Module):
    """Energy ``E(x, params, load) = sum of terms`` on ``n_nodes`` nodes, plus Dirichlet data."""

    terms: tuple
    n_nodes: int = eqx.field(static=True)
    fixed_mask: Any = None
    prescribed: Callable | None = eqx.field(static=True, default=None)

    def energy(self, x, params, load=None):
        return sum(t.energy(x, params, load) for t in self.terms)

    def with_terms(self, *extra: ElementTerm) -> Problem:
        """A copy with extra terms appended (e.g. contact)."""
        return Problem(terms=tuple(self.terms) + tuple(extra), n_nodes=self.n_nodes,
                       fixed_mask=self.fixed_mask, prescribed=self.prescribed)

    def with_dirichlet(self, fixed_mask, prescribed: Callable | None = None) -> Problem:
        """A copy with fixed DOFs (n,3) bool and optional ``prescribed(load, x_prev)``."""
        fm = None if fixed_mask is None else np.asarray(fixed_mask, dtype=bool)
        return Problem(terms=self.terms, n_nodes=self.n_nodes, fixed_mask=fm,
                       prescribed=prescribed)


def callable_problem(energy_fn: Callable, n_nodes: int) -> Problem:
    """Wrap a plain ``energy_fn(x, params)`` as one dense element over all nodes.

    Only for small problems (the Hessian is dense, 3n x 3n).
    """

    def fn(xl, data, params, load):
        return energy_fn(xl, params)

    return Problem(terms=(ElementTerm(conn=jnp.arange(n_nodes)[None, :], fn=fn, data=None,
                                      project=False, name="dense"),),
                   n_nodes=n_nodes)
