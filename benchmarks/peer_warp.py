"""Peer cloth solver for the sphere-drape benchmark: NVIDIA Warp 1.9 ``warp.sim`` VBD.

A flat square sheet, centre vertex held at the sphere's top, drapes under gravity over a
rigid sphere. This module only needs numpy and (at call time) ``warp-lang>=1.9,<1.10``,
the optional ``peers`` extra of jaxtex: ``warp.sim`` was removed from warp-lang 1.10.
It is never imported by the jaxtex package itself.

Geometry: z is up, the sphere centre is at the origin, the sheet starts flat at
``z = sphere_radius_m + gap_m`` with its centre above the sphere's pole. The ground plane
(if any) is at ``ground_z_m``.

Material mapping (fabric -> Warp VBD parameters), documented in :func:`warp_cloth_parameters`:

* Warp VBD's triangle energy is isotropic St. Venant-Kirchhoff per unit area,
  ``W = mu |E|^2 + lambda/2 (tr E)^2`` with ``mu = tri_ke`` and ``lambda = tri_ka``
  (``warp/sim/integrator_vbd.py: evaluate_stvk_force_hessian``). In the orthotropic
  notation ``W = 1/2 E:A:E`` that is ``a1111 = a2222 = 2 mu + lambda``,
  ``a1122 = lambda``, ``a1212 = mu``. An isotropic law cannot hold sample A's
  a1111 = 8559 N/m, a1212 = 311 N/m and a1122 = 14 N/m at once; we keep the
  yarn-direction tensile stiffness and the shear stiffness exact,
  ``tri_ke = a1212``, ``tri_ka = a1111 - 2 a1212``, and accept a large a1122
  (7937 N/m instead of 14 N/m) and 45-degree shear equal to a1212 (the fabric is
  much stiffer there, (a1111 - a1122)/2).
* ``tri_kd`` (s) is Warp VBD's membrane damping. It acts per vertex as
  ``f = -tri_kd * H_ii * v_i`` with the vertex's own 3x3 membrane Hessian block, i.e. a
  drag on the *absolute* in-plane velocity, not on strain rates: it does not change the
  equilibrium but slows the in-plane draw-in of a drape a lot. With this stiff fabric
  (a1111 = 8559 N/m on ~4e-6 kg nodes) VBD's 10 Gauss-Seidel sweeps per step do not
  converge, and at dt = 2 ms runs with tri_kd = 0, 1e-6 and 1e-5 s blew up (strains
  > 100 %); 3e-5 and 5e-5 s stayed stable (measured on 2k-triangle meshes, 1.6 s
  simulated); 1e-4 s is stable but freezes the sheet into a tent. Default 5e-5 s.
  Lowering it to 1e-5 s after the first 0.3 s (``late_damping_s``) also blew up (2048
  triangles, at about 1.8 s simulated, strains > 200 %).
* Bending: Warp's hinge energy per interior edge is ``1/2 edge_ke |e| (theta - theta0)^2``
  (``evaluate_dihedral_angle_based_bending_force_hessian``: the force carries the rest
  edge length). One uniform ``edge_ke`` (N*m/m = N) is calibrated on the actual mesh so
  that isometric cylindrical bending to curvature kappa, averaged over the cylinder axis
  at 0, 45, 90 and 135 degrees, stores ``D/2 kappa^2 * area`` (the plate energy of an
  isotropic bending stiffness D, N*m): ``edge_ke = D kappa^2 A / mean(sum |e| theta_e^2)``.
* ``density`` = areal density (kg/m^2); vertex masses are lumped area/3 per triangle.
* Contact: Warp's penalty ``soft_contact_ke`` (N/m per particle) on the sphere shape and
  the ground, Coulomb friction ``mu`` (shape material for the sphere,
  ``soft_contact_mu`` for the ground). Contact acts at ``particle_radius`` from a shape,
  so the Warp sphere is built with radius ``sphere_radius_m - particle_radius_m`` and the
  contact surface sits exactly at ``sphere_radius_m``.
"""

from __future__ import annotations

import time

import numpy as np

# Sample A (jaxtex/data/fabrics.toml, [reference.A]; 1 Pa*mm = 1e-3 N/m).
A1111_N_PER_M = 8559.0
A1212_N_PER_M = 311.2
BENDING_N_M = 5.0e-6
AREAL_DENSITY_KG_M2 = 0.080


def grid_square_mesh(side_m: float, n_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """Uniform right-triangle grid of a square, centred on the origin in the z=0 plane.

    Returns ``vertices (n,3)`` (m) and ``triangles (2*n_cells^2, 3)`` (counter-clockwise
    seen from +z). Every cell is split along the same diagonal, so the mesh is centrally
    symmetric (a 180-degree turn about the centre maps it onto itself). With an even
    ``n_cells`` a vertex sits at the centre.
    """
    if n_cells < 2:
        raise ValueError(f"n_cells={n_cells}: expected an integer >= 2")
    s = np.linspace(-side_m / 2, side_m / 2, n_cells + 1)
    xx, yy = np.meshgrid(s, s, indexing="xy")
    vertices = np.stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)], axis=1)
    idx = np.arange((n_cells + 1) ** 2).reshape(n_cells + 1, n_cells + 1)  # [iy, ix]
    v00 = idx[:-1, :-1].ravel()
    v10 = idx[:-1, 1:].ravel()
    v01 = idx[1:, :-1].ravel()
    v11 = idx[1:, 1:].ravel()
    triangles = np.concatenate(
        [np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)], axis=0
    ).astype(np.int64)
    return vertices, triangles


def interior_edges(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Edges shared by two triangles: ``(edge (m,2) vertex ids, opposite (m,2) vertex ids)``."""
    tri = np.asarray(triangles)
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]], axis=0)
    opp = np.concatenate([tri[:, 2], tri[:, 0], tri[:, 1]], axis=0)
    key = np.sort(e, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    key, opp = key[order], opp[order]
    same = np.all(key[1:] == key[:-1], axis=1)
    i = np.nonzero(same)[0]
    return key[i], np.stack([opp[i], opp[i + 1]], axis=1)


def _dihedral_angles(x: np.ndarray, edges: np.ndarray, opposite: np.ndarray) -> np.ndarray:
    a, b = x[edges[:, 0]], x[edges[:, 1]]
    c, d = x[opposite[:, 0]], x[opposite[:, 1]]
    n1 = np.cross(b - a, c - a)
    n2 = np.cross(d - a, b - a)
    n1 /= np.linalg.norm(n1, axis=1, keepdims=True)
    n2 /= np.linalg.norm(n2, axis=1, keepdims=True)
    return np.arccos(np.clip(np.sum(n1 * n2, axis=1), -1.0, 1.0))


def hinge_stiffness_for_plate(
    bending_N_m: float, vertices: np.ndarray, triangles: np.ndarray, kappa_per_m: float = 2.0
) -> float:
    """Uniform Warp ``edge_ke`` (N) whose hinge energy matches plate bending ``D/2 kappa^2``.

    The flat mesh is wrapped isometrically onto cylinders of curvature ``kappa_per_m``
    with the axis at 0, 45, 90 and 135 degrees; ``edge_ke = D kappa^2 A / mean_k S_k`` with
    ``S_k = sum_e |e| theta_e^2`` (Warp's hinge energy is ``1/2 edge_ke |e| theta^2``).
    """
    x0 = np.asarray(vertices, dtype=float)
    tri = np.asarray(triangles)
    edges, opp = interior_edges(tri)
    elen = np.linalg.norm(x0[edges[:, 1]] - x0[edges[:, 0]], axis=1)
    cr = np.cross(x0[tri[:, 1]] - x0[tri[:, 0]], x0[tri[:, 2]] - x0[tri[:, 0]])
    area = 0.5 * np.sum(np.linalg.norm(cr, axis=1))
    sums = []
    for ang in np.deg2rad([0.0, 45.0, 90.0, 135.0]):
        u = x0[:, 0] * np.cos(ang) + x0[:, 1] * np.sin(ang)  # arc coordinate
        w = -x0[:, 0] * np.sin(ang) + x0[:, 1] * np.cos(ang)  # along the axis
        xc = np.stack(
            [np.sin(kappa_per_m * u) / kappa_per_m, w, (1 - np.cos(kappa_per_m * u)) / kappa_per_m],
            axis=1,
        )
        th = _dihedral_angles(xc, edges, opp)
        sums.append(np.sum(elen * th**2))
    return float(bending_N_m * kappa_per_m**2 * area / np.mean(sums))


def warp_cloth_parameters(
    vertices: np.ndarray,
    triangles: np.ndarray,
    a1111_N_per_m: float = A1111_N_PER_M,
    a1212_N_per_m: float = A1212_N_PER_M,
    bending_N_m: float = BENDING_N_M,
    areal_density_kg_m2: float = AREAL_DENSITY_KG_M2,
    damping_s: float = 1.0e-4,
) -> dict:
    """Fabric stiffness -> Warp VBD cloth parameters (mapping in the module docstring)."""
    if not a1111_N_per_m > 2 * a1212_N_per_m > 0:
        raise ValueError(
            f"a1111_N_per_m={a1111_N_per_m}, a1212_N_per_m={a1212_N_per_m}: expected "
            "a1111 > 2*a1212 > 0 (isotropic StVK needs lambda = a1111 - 2 a1212 > 0)"
        )
    return {
        "tri_ke": float(a1212_N_per_m),
        "tri_ka": float(a1111_N_per_m - 2 * a1212_N_per_m),
        "tri_kd": float(damping_s),
        "edge_ke": hinge_stiffness_for_plate(bending_N_m, vertices, triangles),
        "edge_kd": 0.0,
        "density": float(areal_density_kg_m2),
    }


def _centre_vertex(vertices: np.ndarray) -> int:
    return int(np.argmin(np.linalg.norm(vertices[:, :2], axis=1)))


def run_warp_sphere_drape(
    side_m: float = 0.45,
    element_m: float = 0.45 / 64,
    sphere_radius_m: float = 0.10,
    *,
    vertices: np.ndarray | None = None,
    triangles: np.ndarray | None = None,
    a1111_N_per_m: float = A1111_N_PER_M,
    a1212_N_per_m: float = A1212_N_PER_M,
    bending_N_m: float = BENDING_N_M,
    areal_density_kg_m2: float = AREAL_DENSITY_KG_M2,
    gap_m: float = 1.0e-3,
    ground_z_m: float | None = None,
    pin_centre: bool = True,
    friction_mu: float = 0.0,
    contact_ke_N_per_m: float = 1.0e3,
    contact_kd: float = 1.0e-2,
    particle_radius_m: float = 1.0e-3,
    damping_s: float = 5.0e-5,
    dt_s: float = 2.0e-3,
    n_steps: int = 1000,
    iterations: int = 10,
    velocity_decay: float = 1.0,
    record_every: int = 0,
    rest_speed_m_s: float = 0.0,
    late_damping_s: float | None = None,
    late_after_s: float = 0.0,
    on_record=None,
    device: str = "cpu",
    quiet: bool = True,
) -> dict:
    """Drape a square sheet over a rigid sphere with Warp's VBD integrator (CPU).

    Either give ``vertices (n,3)``/``triangles (m,3)`` of a flat sheet in z=0 (m), or a
    uniform grid of ``round(side_m/element_m)`` cells per side is built. ``dt_s`` is the
    time step (s), ``iterations`` the VBD Gauss-Seidel sweeps per step; ``velocity_decay``
    multiplies all velocities after each step (1 = none) to reach rest sooner.

    Rest criterion: with ``rest_speed_m_s`` > 0 and ``record_every`` > 0 the loop stops
    early at the first check (every ``record_every`` steps) where the largest node speed
    is below ``rest_speed_m_s``; ``at_rest`` in the result says whether that happened
    within ``n_steps``. ``late_damping_s``: if given, ``tri_kd`` is switched to this
    value after ``late_after_s`` of simulated time (a larger drag for the impact, a
    smaller one so that the hanging skirt is not held back by VBD's drag on absolute
    in-plane velocity). ``on_record(step, max_speed)`` is called at each check.

    Returns a dict: ``positions`` (n,3) final (m, float64), ``rest_vertices``,
    ``triangles``, ``seconds`` (wall time of the stepping loop, excluding kernel
    compilation and model building), ``compile_seconds`` (import, model building, kernel
    compilation or cache load, one warm-up step), ``seconds_per_step``, ``steps`` (taken),
    ``dt_s``,
    ``sim_time_s``, ``max_speed_m_s`` (final), ``max_penetration_m`` (into the sphere of
    ``sphere_radius_m``; the ground is not counted), ``max_edge_strain`` (final),
    ``params`` (the Warp parameters used), ``history`` (list of (step, max_speed) pairs
    when ``record_every`` > 0), ``finite`` (all positions finite), ``at_rest`` and
    ``rest_speed_m_s`` (the criterion; None when not checked).
    """
    t_setup = time.perf_counter()
    import warp as wp
    import warp.sim
    from warp.sim.model import PARTICLE_FLAG_ACTIVE

    if quiet:
        wp.config.quiet = True
    wp.init()

    if vertices is None:
        n_cells = int(round(side_m / element_m))
        vertices, triangles = grid_square_mesh(side_m, n_cells)
    vertices = np.asarray(vertices, dtype=float)
    triangles = np.asarray(triangles, dtype=np.int64)
    if triangles is None or triangles.ndim != 2 or triangles.shape[1] != 3:
        raise ValueError("triangles: expected an (m,3) integer array")
    if np.ptp(vertices[:, 2]) > 1e-12:
        raise ValueError("vertices: expected a flat sheet in the z=0 plane")

    params = warp_cloth_parameters(
        vertices, triangles, a1111_N_per_m, a1212_N_per_m, bending_N_m, areal_density_kg_m2,
        damping_s,
    )
    z0 = sphere_radius_m + gap_m

    builder = wp.sim.ModelBuilder(up_vector=(0.0, 0.0, 1.0), gravity=-9.81)
    builder.add_cloth_mesh(
        pos=wp.vec3(0.0, 0.0, z0),
        rot=wp.quat_identity(),
        scale=1.0,
        vel=wp.vec3(0.0, 0.0, 0.0),
        vertices=[wp.vec3(*v) for v in vertices],
        indices=triangles.ravel().tolist(),
        density=params["density"],
        tri_ke=params["tri_ke"],
        tri_ka=params["tri_ka"],
        tri_kd=params["tri_kd"],
        edge_ke=params["edge_ke"],
        edge_kd=params["edge_kd"],
        particle_radius=particle_radius_m,
    )
    if pin_centre:
        c = _centre_vertex(vertices)
        builder.particle_mass[c] = 0.0
        builder.particle_flags[c] = wp.uint32(
            int(builder.particle_flags[c]) & ~int(PARTICLE_FLAG_ACTIVE)
        )
    builder.add_shape_sphere(
        body=-1,
        pos=wp.vec3(0.0, 0.0, 0.0),
        radius=sphere_radius_m - particle_radius_m,
        mu=friction_mu,
        has_ground_collision=False,
    )
    if ground_z_m is not None:
        builder.set_ground_plane(normal=(0.0, 0.0, 1.0), offset=-ground_z_m)
    builder.color()
    model = builder.finalize(device=device)
    model.ground = ground_z_m is not None
    model.soft_contact_ke = contact_ke_N_per_m
    model.soft_contact_kd = contact_kd
    model.soft_contact_mu = friction_mu
    model.soft_contact_margin = max(4 * particle_radius_m, 5e-3)

    integrator = warp.sim.VBDIntegrator(model, iterations=iterations)
    s0, s1 = model.state(), model.state()

    def step(a, b):
        warp.sim.collide(model, a)
        a.clear_forces()
        integrator.simulate(model, a, b, dt_s)
        if velocity_decay != 1.0:
            b.particle_qd.assign(b.particle_qd.numpy() * velocity_decay)

    # Compile every kernel (cached on disk afterwards) and warm up outside the timing,
    # on throw-away states so the timed run starts from the same flat sheet.
    w0, w1 = model.state(), model.state()
    step(w0, w1)
    wp.synchronize()
    setup_seconds = time.perf_counter() - t_setup

    history = []
    at_rest = False
    late_step = None if late_damping_s is None else int(round(late_after_s / dt_s))
    steps_done = 0
    t0 = time.perf_counter()
    for k in range(n_steps):
        if late_step is not None and k == late_step:
            mat = model.tri_materials.numpy()
            mat[:, 2] = late_damping_s
            model.tri_materials.assign(mat)
        step(s0, s1)
        s0, s1 = s1, s0
        steps_done = k + 1
        if record_every and (k + 1) % record_every == 0:
            v = s0.particle_qd.numpy()
            vmax = float(np.max(np.linalg.norm(v, axis=1)))
            history.append((k + 1, vmax))
            if on_record is not None:
                on_record(k + 1, vmax)
            if not np.isfinite(vmax):
                break
            if rest_speed_m_s > 0 and vmax < rest_speed_m_s:
                at_rest = True
                break
    wp.synchronize()
    seconds = time.perf_counter() - t0
    n_steps = steps_done

    x = s0.particle_q.numpy().astype(np.float64)
    v = s0.particle_qd.numpy().astype(np.float64)
    rest = vertices + np.array([0.0, 0.0, z0])
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    l0 = np.linalg.norm(rest[e[:, 1]] - rest[e[:, 0]], axis=1)
    l1 = np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1)
    pen = sphere_radius_m - np.linalg.norm(x, axis=1)
    return {
        "positions": x,
        "rest_vertices": vertices,
        "triangles": triangles,
        "seconds": seconds,
        "seconds_per_step": seconds / max(n_steps, 1),
        "compile_seconds": setup_seconds,
        "steps": n_steps,
        "dt_s": dt_s,
        "iterations": iterations,
        "sim_time_s": n_steps * dt_s,
        "max_speed_m_s": float(np.max(np.linalg.norm(v, axis=1))),
        "median_speed_m_s": float(np.median(np.linalg.norm(v, axis=1))),
        "max_penetration_m": float(max(np.max(pen), 0.0)),
        "max_edge_strain": float(np.max(np.abs(l1 / l0 - 1.0))),
        "params": params,
        "history": history,
        "finite": bool(np.all(np.isfinite(x))),
        "at_rest": at_rest if rest_speed_m_s > 0 else None,
        "rest_speed_m_s": float(rest_speed_m_s) if rest_speed_m_s > 0 else None,
        "late_damping_s": late_damping_s,
        "late_after_s": float(late_after_s) if late_damping_s is not None else None,
        "n_vertices": int(len(vertices)),
        "n_triangles": int(len(triangles)),
        "warp_version": wp.__version__,
    }
