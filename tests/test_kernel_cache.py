"""Traced kernels kept between processes (jaxtex.kernel_cache): same results, right keys."""

import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxtex import kernel_cache

SCRIPT = """
import sys, numpy as np, jax.numpy as jnp
import jaxtex
from jaxtex.kernel_cache import kernel
from jaxtex.solve.newton import energy_and_grad
from jaxtex.sheet.energy import sheet_problem
from jaxtex.sheet.handover import stiffness_from_entries, uniform_material
from jaxtex.sheet.mesh import square_mesh
mesh = square_mesh(0.04, 0.01)
st = stiffness_from_entries(8559.0, 6000.0, 311.2, 14.2, 2e-4, 1.5e-4, 0.08)
mat = uniform_material(mesh.n_tris, st.A, st.D, 0.08, 0.3)
x = mesh.reference_positions() + 1e-3 * jnp.sin(40.0 * mesh.reference_positions())
E, g = energy_and_grad(sheet_problem(mesh), x, mat)
np.save(sys.argv[1], np.concatenate([[float(E)], np.asarray(g).ravel()]))
"""


def _run(cache, out):
    env = dict(os.environ, JAXTEX_CACHE_DIR=str(cache))
    subprocess.run([sys.executable, "-c", SCRIPT, str(out)], check=True, env=env,
                   timeout=300)
    return np.load(str(out) + ".npy")


def test_second_process_loads_the_exported_kernel_with_identical_results(tmp_path):
    a = _run(tmp_path / "c", tmp_path / "a")
    files = sorted(os.listdir(tmp_path / "c" / "kernels"))
    assert files and all(f.endswith(".jaxexport") for f in files)
    b = _run(tmp_path / "c", tmp_path / "b")
    assert sorted(os.listdir(tmp_path / "c" / "kernels")) == files  # nothing new traced
    np.testing.assert_array_equal(a, b)


def _key(*args):
    out: list = []
    kernel_cache._describe(args, out)
    return "|".join(out)


def test_keys_name_functions_by_module_and_arrays_by_shape():
    from jaxtex.scenes.drape import _contact_fn as drape_contact
    from jaxtex.sheet.energy import material_of

    assert _key(drape_contact) != _key(material_of)
    assert "jaxtex.scenes.drape._contact_fn" in _key(drape_contact)
    assert _key(np.zeros(3)) != _key(np.zeros(4))
    assert _key(np.zeros(3)) == _key(np.ones(3))  # values are traced, not keyed
    assert _key(1.0) != _key(2.0)  # static scalars are keyed


@pytest.mark.parametrize("fn", [lambda x: x, np.sin, object()])
def test_closures_lambdas_and_foreign_callables_are_not_cached(fn):
    # a closure constant or a user function could change behind the same name: such
    # calls take the plain jit path (two forces in a lambda must not share a kernel)
    with pytest.raises(kernel_cache._Uncacheable):
        _key(fn)
    force = 0.5

    def closure(x):
        return force * x

    with pytest.raises(kernel_cache._Uncacheable):
        _key(closure)


def test_same_named_lambdas_with_other_constants_give_other_results(tmp_path, monkeypatch):
    from jaxtex import compile_cache

    monkeypatch.setattr(compile_cache, "cache_dir", str(tmp_path))

    def apply(f, x):
        return f(x)

    k = kernel_cache.kernel(apply)
    outs = [float(k(lambda x, c=c: c * x, jnp.asarray(2.0))) for c in (1.0, 3.0)]
    assert outs == [2.0, 6.0]


def test_traced_calls_bypass_the_export():
    def f(x):
        return jnp.sin(x)

    k = kernel_cache.kernel(f)
    g = jax.grad(lambda x: k(x))(0.3)  # under grad: the plain filter_jit path
    assert float(g) == pytest.approx(np.cos(0.3), rel=1e-15)


def test_bound_kernel_is_the_kernel_with_the_fixed_arguments(tmp_path, monkeypatch):
    # bind() must compute exactly what the full call computes (same executable, same
    # leaves), for new values of the free argument, and fall back to the full call for
    # a free value of another shape
    from jaxtex import compile_cache

    monkeypatch.setattr(compile_cache, "cache_dir", str(tmp_path))

    def energy(p, x, scale):
        return scale * jnp.sum(p["k"] * jnp.sin(x) ** 2) + p["c"]

    k = kernel_cache.kernel(energy)
    p = {"k": jnp.arange(1.0, 5.0), "c": jnp.asarray(0.25)}
    x0 = jnp.zeros(4)
    b = k.bind((1,), p, x0, 3.0)
    rng = np.random.default_rng(1)
    for _ in range(3):
        x = rng.standard_normal(4)
        assert float(b(x)) == float(k(p, jnp.asarray(x), 3.0))
        assert float(b(x)) == pytest.approx(3.0 * np.sum(np.arange(1.0, 5.0) * np.sin(x) ** 2)
                                            + 0.25, rel=1e-14)
    x6 = rng.standard_normal(6)  # another shape: broadcast against p["k"] fails as in k
    with pytest.raises(TypeError):
        b(x6)
    with pytest.raises(TypeError):
        k.bind((2,), p, x0, 3.0)  # a static (non-array) argument cannot be free
