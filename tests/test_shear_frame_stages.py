"""Shear-frame stages: clamped edges in bending, clamping pretension, the three stages.

References are independent of this code: the clamped and simply supported beam under a
uniform load, the shear buckling coefficients of a square plate, the tension-field limit
of a pretensioned membrane in shear, and the trellising kinematics (a pretension does no
work in pure shear of bar-parallel yarns).
"""

import math

import jax.numpy as jnp
import numpy as np
import pytest
import scipy.sparse.linalg as spla

from jaxtex.errors import JaxtexError
from jaxtex.scenes import shear_frame as sf
from jaxtex.unitcell import shear as sl

L = 0.4


def _strip_centre_deflection(clamped: bool, h=0.01, span=0.3, width=0.06, D=1e-4, q=1.0):
    """Centre deflection (m) and edge slope of a strip (free long edges, d1122 = 0: a beam)
    held at x = +-span/2 under a uniform load q (N/m^2); z-only linear solve."""
    from jaxtex.sheet.energy import bending_term
    from jaxtex.sheet.material import from_entries
    from jaxtex.sheet.mesh import rect_mesh
    from jaxtex.solve.newton import hessian_matrix
    from jaxtex.solve.problem import Problem

    mesh = rect_mesh(span, width, h)
    X = np.asarray(mesh.X)
    mat = from_entries(mesh, 1e4, 1e4, 1e2, 0.0, D, D, 0.1)
    ends = np.flatnonzero(np.abs(np.abs(X[:, 0]) - span / 2) < 1e-9)
    hy = width / round(width / h)
    lengths = np.where(np.abs(np.abs(X[ends, 1]) - width / 2) < 1e-9, hy / 2, hy)
    normals = np.stack([-np.sign(X[ends, 0]), np.zeros(len(ends))], axis=1)
    hx = span / round(span / h)
    terms = (bending_term(mesh),)
    k = 1e3 * D / hx if clamped else 0.0
    if clamped:
        terms += (sf.edge_rotation_term(X, ends, normals, lengths, hx),)
    fixed = np.ones((mesh.n_nodes, 3), bool)
    fixed[:, 2] = False
    fixed[ends, 2] = True
    area = np.zeros(mesh.n_nodes)
    np.add.at(area, np.asarray(mesh.tris).ravel(), np.repeat(np.asarray(mesh.area) / 3, 3))
    x0 = np.concatenate([X, np.zeros((mesh.n_nodes, 1))], axis=1)
    K, _ = hessian_matrix(Problem(terms=terms, n_nodes=mesh.n_nodes), x0,
                          {"material": mat, "clamp_rotation_N": jnp.asarray(k)},
                          fixed_mask=fixed)
    free = ~fixed[:, 2]
    z = np.zeros(mesh.n_nodes)
    z[free] = spla.spsolve(K.tocsc(), -q * area[free])
    centre = np.argmin(np.abs(X[:, 0]) + np.abs(X[:, 1]))
    # edge slope at x = -span/2, y = 0: one-sided, second order
    e0 = np.argmin(np.abs(X[:, 0] + span / 2) + np.abs(X[:, 1]))
    e1 = np.argmin(np.abs(X[:, 0] + span / 2 - hx) + np.abs(X[:, 1]))
    e2 = np.argmin(np.abs(X[:, 0] + span / 2 - 2 * hx) + np.abs(X[:, 1]))
    slope = (-3 * z[e0] + 4 * z[e1] - z[e2]) / (2 * hx)
    return -z[centre], slope


def test_clamped_strip_matches_clamped_beam():
    """Uniform load on a strip: w = 5 q L^4 / (384 D) simply supported (the present
    position-only edges), q L^4 / (384 D) clamped (the rotational clamp term): factor 5."""
    span, D, q = 0.3, 1e-4, 1.0
    w_ss, slope_ss = _strip_centre_deflection(False)
    w_cl, slope_cl = _strip_centre_deflection(True)
    assert w_ss == pytest.approx(5 * q * span**4 / (384 * D), rel=1e-2)
    assert w_cl == pytest.approx(q * span**4 / (384 * D), rel=1.5e-2)
    assert w_ss / w_cl == pytest.approx(5.0, rel=2e-2)
    # rotation at the clamp: held (the simply supported slope is q L^3 / (24 D))
    assert abs(slope_ss) == pytest.approx(q * span**3 / (24 * D), rel=3e-2)
    assert abs(slope_cl) < 2e-3 * abs(slope_ss)


@pytest.mark.slow
def test_square_plate_shear_buckling_clamped_vs_simply_supported():
    """No pretension, constant shear stiffness: onset a1212 gamma_cr = k_s pi^2 D / L^2 with
    the square plate's k_s = 9.34 (simply supported) and 14.71 (clamped); the
    non-conforming element converges from below (12x12 grid)."""
    a, D = 100.0, 1e-3
    props = sf.SheetProperties(2e4, 2e4, 20.0, D, D, 0.5)
    law = sl.make_law(a)
    el = L / 12
    ks, gs = {}, {}
    k_cl = sf.clamped_rotation_stiffness(props, el)
    for name, k in (("simply", 0.0), ("clamped", k_cl), ("k_to_0", 1e-12 * k_cl)):
        gs[name] = sf.onset_angle(law, props, element_m=el, gamma_max_deg=1.0, n=6, n_bisect=6,
                                  clamping=sf.FrameClamping(rotation_stiffness_N=k))
        ks[name] = a * gs[name] * L**2 / (math.pi**2 * D)
    assert ks["simply"] == pytest.approx(9.34, rel=0.05)
    assert ks["clamped"] == pytest.approx(14.71, rel=0.05)
    assert ks["clamped"] / ks["simply"] == pytest.approx(14.71 / 9.34, rel=0.04)
    # the clamp term is continuous at k = 0 (the present, position-only edges)
    assert gs["k_to_0"] == pytest.approx(gs["simply"], rel=1e-9)


def test_onset_increases_with_pretension_to_the_tension_field_limit():
    """The onset angle grows monotonically with the clamping pretension N0; for a membrane
    (bending negligible) wrinkles appear when the shear stress reaches the yarn tension:
    a1212 gamma_cr -> N0 (principal stresses N0 +- tau)."""
    a = 100.0
    props = sf.SheetProperties(2e4, 2e4, 20.0, 1e-3, 1e-3, 0.5)
    law = sl.make_law(a)
    onsets = [sf.onset_angle(law, props, element_m=L / 12, gamma_max_deg=8.0, n=9, n_bisect=6,
                             clamping=sf.FrameClamping(pretension_N_per_m=n0))
              for n0 in (0.0, 3.0, 10.0)]
    assert all(g is not None for g in onsets)
    assert np.all(np.diff(onsets) > 0), onsets
    membrane = sf.SheetProperties(2e4, 2e4, 20.0, 1e-5, 1e-5, 0.5)
    g3 = sf.onset_angle(law, membrane, element_m=L / 12, gamma_max_deg=4.0, n=9, n_bisect=6,
                        clamping=sf.FrameClamping(pretension_N_per_m=3.0))
    assert a * g3 / 3.0 == pytest.approx(1.0, abs=0.03)


def test_nominal_terms_are_the_present_model():
    """At their nominal values (rotation stiffness 0, pretension 0, perturbation seed) the
    terms leave the model as it was, bit for bit; and a pretension does no work in pure
    shear of bar-parallel yarns (flat path = the homogeneous closed form)."""
    law = sl.make_law(60.0)
    props = sf.SheetProperties(5e3, 5e3, 20.0, 1e-4, 1e-4, 0.5)
    np.testing.assert_array_equal(sf.pretension_stretch(props, 0.0), [1.0, 1.0])
    kw = dict(element_m=L / 6, gamma_max_deg=6.0, n_steps=2)
    base = sf.shear_frame(law, props, **kw)
    nominal = sf.shear_frame(law, props, clamping=sf.FrameClamping(0.0, 0.0),
                             stress_free_imperfection=False, **kw)
    for f in ("force_N", "amplitude_m", "min_eig_flat"):
        np.testing.assert_array_equal(getattr(base, f), getattr(nominal, f))
    assert base.onset_gamma_rad == nominal.onset_gamma_rad
    flat = sf.shear_frame(law, props, element_m=L / 6, gamma_max_deg=30.0, n_steps=3,
                          out_of_plane=False, eig_check=False,
                          clamping=sf.FrameClamping(0.0, 50.0))
    np.testing.assert_allclose(flat.force_N[1:], flat.fast_force_N[1:], rtol=1e-2)


def test_three_stages_pretensioned_jamming_fabric():
    """Pretension N0 and a law that jams at acos(0.8) = 36.9 deg: flat and on the
    homogeneous path up to the onset (a1212 gamma ~ N0), below it after the onset (the
    wrinkles relieve part of the shear: a lower slope), then stiffening past the locking
    angle; force monotone."""
    a, n0 = 60.0, 15.0
    law = sl.make_law(a, jam_stiffness=(300.0, 300.0), cover=(0.8, 0.8))
    props = sf.SheetProperties(5e3, 5e3, 20.0, 1e-4, 1e-4, 0.5)
    r = sf.shear_frame(law, props, element_m=L / 6, gamma_max_deg=50.0, n_steps=10,
                       clamping=sf.FrameClamping(0.0, n0))
    names = [s[0] for s in r.stages]
    assert names == ["pre_buckling", "post_buckling", "locking"], r.stages
    on = r.onset_gamma_rad
    assert a * on == pytest.approx(n0, rel=0.2)         # tension-field estimate
    assert r.stages[2][1] == pytest.approx(math.acos(0.8))
    F, Ff, g = r.force_N, r.fast_force_N, r.gamma_rad
    assert np.all(np.diff(F) > 0)
    pre = g < on
    np.testing.assert_allclose(F[pre][1:], Ff[pre][1:], rtol=1e-3)
    assert np.max(r.amplitude_m[pre][1:]) < 1e-6 * L      # flat before the onset
    assert r.amplitude_m[-1] > 1e-2 * L
    slope = np.diff(F) / np.diff(g)
    mid = 0.5 * (g[1:] + g[:-1])
    post = (mid > on + 0.05) & (mid < math.acos(0.8))
    s_post = slope[post].mean()
    s_lock = slope[mid > math.acos(0.8) + 0.02].mean()
    fast_slope = (np.diff(Ff) / np.diff(g))[post].mean()
    assert s_post < 0.93 * fast_slope                    # the slope change at the onset
    last_post = np.flatnonzero(g < math.acos(0.8))[-1]
    assert F[last_post] < 0.95 * Ff[last_post]
    assert s_lock > 2.0 * s_post                         # locking stiffens it again


def test_bad_clamping_inputs():
    law = sl.make_law(60.0)
    props = sf.SheetProperties(2e4, 2e4, 20.0, 2e-3, 2e-3, 0.5)
    with pytest.raises(JaxtexError, match="pretension_N_per_m"):
        sf.pretension_stretch(props, -1.0)
    with pytest.raises(JaxtexError, match="rotation_stiffness_N"):
        sf.onset_angle(law, props, element_m=L / 4,
                       clamping=sf.FrameClamping(rotation_stiffness_N=float("nan")))


def test_cli_clamping_errors(capsys):
    from jaxtex.cli import main

    base = ["shear-frame", "--a1212", "50", "--a1111", "2e4", "--a2222", "2e4",
            "--bending", "1e-3"]
    for opt, bad, word in (("--clamp", "foo", "--clamp"), ("--pretension", "-1",
                                                             "--pretension")):
        rc = main(base + [opt, bad])
        err = capsys.readouterr().err
        assert rc == 2 and err.count("\n") == 1 and word in err


def test_rest_shape_bending_is_stress_free_in_its_own_shape():
    """The stress-free seed: the bending energy vanishes on the rest shape (and on it plus
    any affine map), and equals the flat sheet's bending energy of x - x_rest."""
    from jaxtex.sheet.energy import bending_term
    from jaxtex.sheet.material import from_entries
    from jaxtex.sheet.mesh import square_mesh

    mesh = square_mesh(L, L / 6)
    X = np.asarray(mesh.X)
    params = {"material": from_entries(mesh, 5e3, 5e3, 60.0, 20.0, 1e-4, 1e-4, 0.5)}
    z_rest = 1e-3 * np.sin(np.pi * (X[:, 0] / L + 0.5)) * np.sin(2 * np.pi * (X[:, 1] / L + 0.5))
    term = sf.rest_shape_bending_term(mesh, z_rest)
    flat = bending_term(mesh)
    affine = np.array([[1.01, 0.02, 0.003], [-0.01, 0.99, -0.002]])
    x_rest = np.concatenate([X @ affine[:, :2].T, (X @ affine[:, 2] + z_rest)[:, None]], axis=1)
    e_rest = float(term.energy(jnp.asarray(x_rest), params, None))
    x_flat = np.concatenate([X, np.zeros((len(X), 1))], axis=1)
    e_flat_seed = float(flat.energy(jnp.asarray(x_flat + np.c_[0 * X, z_rest]), params, None))
    assert abs(e_rest) < 1e-12 * e_flat_seed
    rng = np.random.default_rng(1)
    x = x_flat + 1e-3 * rng.normal(size=x_flat.shape)
    np.testing.assert_allclose(
        float(term.energy(jnp.asarray(x), params, None)),
        float(flat.energy(jnp.asarray(x - np.c_[0 * X, z_rest]), params, None)), rtol=1e-12)
