"""A small (mu/mu_w, lambda)-CMA-ES: the derivative-free baseline and fallback step.

The standard algorithm of Hansen (2016, "The CMA Evolution Strategy: A Tutorial",
arXiv:1604.00772, the default parameters of its Table 1): sample lambda candidates
x_i = m + sigma B D z_i (z_i ~ N(0, I)), rank them by f, move the mean to the weighted
mean of the best mu, adapt the step size sigma by cumulative step-size adaptation and the
covariance C = B D^2 B^T by the rank-one and rank-mu updates. It works on the
dimensionless design coordinates of :mod:`optimize.design` (unbounded: every sample is
a design inside the bounds). Ask/tell interface, numpy only, deterministic for a given
``seed``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from jaxtex.errors import JaxtexError


class CMAES:
    """CMA-ES state: ``mean`` (n,), ``sigma``; ``ask()`` -> (lambda, n) candidates,
    ``tell(X, f)`` updates from their values. ``popsize`` default 4 + floor(3 ln n)."""

    def __init__(self, x0, sigma0: float, *, popsize: int | None = None, seed: int = 0):
        self.mean = np.asarray(x0, float).copy()
        n = self.n = self.mean.size
        if n < 1 or not (math.isfinite(sigma0) and sigma0 > 0):
            raise JaxtexError(f"CMA-ES needs a start of size >= 1 and sigma0 > 0, got n={n}, "
                              f"sigma0={sigma0!r}")
        self.sigma = float(sigma0)
        self.lam = int(popsize or 4 + math.floor(3 * math.log(n)))
        self.mu = self.lam // 2
        w = math.log(self.mu + 0.5) - np.log(np.arange(1, self.mu + 1))
        self.w = w / w.sum()
        self.mueff = 1.0 / float(np.sum(self.w**2))
        self.cc = (4 + self.mueff / n) / (n + 4 + 2 * self.mueff / n)
        self.cs = (self.mueff + 2) / (n + self.mueff + 5)
        self.c1 = 2 / ((n + 1.3) ** 2 + self.mueff)
        self.cmu = min(1 - self.c1, 2 * (self.mueff - 2 + 1 / self.mueff)
                       / ((n + 2) ** 2 + self.mueff))
        self.damps = 1 + 2 * max(0.0, math.sqrt((self.mueff - 1) / (n + 1)) - 1) + self.cs
        self.chi_n = math.sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n * n))
        self.pc, self.ps = np.zeros(n), np.zeros(n)
        self.B, self.D, self.C = np.eye(n), np.ones(n), np.eye(n)
        self.generation = 0
        self.rng = np.random.default_rng(seed)
        self._z = None

    def ask(self) -> np.ndarray:
        """lambda candidate points (lambda, n)."""
        self._z = self.rng.standard_normal((self.lam, self.n))
        return self.mean + self.sigma * (self._z * self.D) @ self.B.T

    def tell(self, X, f) -> None:
        """Update from candidates ``X`` (lambda, n) (those of the last ``ask``) and their
        values ``f`` (lambda,) (lower is better; non-finite values rank last)."""
        X, f = np.asarray(X, float), np.asarray(f, float)
        f = np.where(np.isfinite(f), f, np.inf)
        idx = np.argsort(f, kind="stable")[: self.mu]
        old = self.mean
        y = (X[idx] - old) / self.sigma
        yw = self.w @ y
        self.mean = old + self.sigma * yw
        n = self.n
        C_inv_half = self.B @ np.diag(1 / self.D) @ self.B.T
        self.ps = ((1 - self.cs) * self.ps
                   + math.sqrt(self.cs * (2 - self.cs) * self.mueff) * C_inv_half @ yw)
        self.generation += 1
        hsig = (np.linalg.norm(self.ps) / math.sqrt(1 - (1 - self.cs) ** (2 * self.generation))
                / self.chi_n) < 1.4 + 2 / (n + 1)
        self.pc = (1 - self.cc) * self.pc + hsig * math.sqrt(
            self.cc * (2 - self.cc) * self.mueff) * yw
        rank_mu = (y.T * self.w) @ y
        self.C = ((1 - self.c1 - self.cmu) * self.C
                  + self.c1 * (np.outer(self.pc, self.pc)
                               + (1 - hsig) * self.cc * (2 - self.cc) * self.C)
                  + self.cmu * rank_mu)
        self.sigma *= math.exp((self.cs / self.damps)
                               * (np.linalg.norm(self.ps) / self.chi_n - 1))
        self.C = 0.5 * (self.C + self.C.T)
        d2, self.B = np.linalg.eigh(self.C)
        self.D = np.sqrt(np.maximum(d2, 1e-300))


def minimize(f: Callable[[np.ndarray], float], x0, sigma0: float, *, max_evals: int,
             popsize: int | None = None, seed: int = 0, target: float | None = None,
             callback: Callable[[int, float, np.ndarray], None] | None = None) -> dict:
    """Run CMA-ES on ``f`` from ``x0`` until ``max_evals`` evaluations (or the best value
    <= ``target``). Returns ``{"x", "f", "evals", "history"}``; ``history`` the best
    value after each evaluation (the convergence record against evaluations).
    ``callback(evals, best_f, best_x)`` after each generation."""
    es = CMAES(x0, sigma0, popsize=popsize, seed=seed)
    best_x, best_f, evals, history = np.asarray(x0, float), math.inf, 0, []
    while evals < max_evals:
        X = es.ask()
        fx = []
        for x in X:
            if evals >= max_evals:
                fx.append(math.inf)
                continue
            v = float(f(x))
            evals += 1
            fx.append(v)
            if v < best_f:
                best_f, best_x = v, x.copy()
            history.append(best_f)
        es.tell(X, fx)
        if callback:
            callback(evals, best_f, best_x)
        if target is not None and best_f <= target:
            break
    return {"x": best_x, "f": best_f, "evals": evals, "history": history}


__all__ = ["CMAES", "minimize"]
