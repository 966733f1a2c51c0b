"""Shear-frame benchmark: one sheet simulation to 55 deg at the default mesh (sample B),
one calibration (Cao 2008 plain Twintex median, friction + jam modulus); and the stages
study (``--stages``): the onset of wrinkling of sample B and of the Cao 2008 plain weave
with and without each delaying term of the real frame (clamped edges in bending, the
clamping pretension, the imperfection), the force-angle curves with the out-of-plane
amplitude and the stages marked.

Targets: simulation <= 20 s, calibration <= 2 min. Prints tables and writes
benchmarks/results/shear_frame.json (timing), benchmarks/results/shear_frame_stages.json
and shear_frame_stages.png (stages). Run: python benchmarks/bench_shear_frame.py
[--timing | --stages] (default both).
"""

from __future__ import annotations

import json
import math
import os
import platform
import time
from pathlib import Path

import jaxtex  # noqa: F401  (x64)


def main() -> dict:
    from jaxtex.fabric import preset
    from jaxtex.io.curve import read_cao2008_band
    from jaxtex.scenes import shear_frame as sf
    from jaxtex.unitcell import homogenize, homogenized_dict
    from jaxtex.unitcell import shear as sl
    from optimize.calibrate_friction import calibrate, target_from_normalised
    from optimize.validate_cao2008 import cao2008_fabric

    fab = preset("B")
    h = homogenized_dict(homogenize(fab))
    law = sl.shear_law(fab)
    props = sf.SheetProperties(h["a1111_N_per_m"], h["a2222_N_per_m"], h["a1122_N_per_m"],
                               h["d11_N_m"], h["d22_N_m"], 0.080)
    t = time.perf_counter()
    sf.shear_frame(law, props, gamma_max_deg=5.0, n_steps=2)  # compile
    compile_s = time.perf_counter() - t
    t, c = time.perf_counter(), time.process_time()
    r = sf.shear_frame(law, props)  # default: 12x12 grid, 11 steps to 55 deg
    sim_s, sim_cpu = time.perf_counter() - t, time.process_time() - c
    band = read_cao2008_band()
    t, c = time.perf_counter(), time.process_time()
    cal = calibrate(cao2008_fabric("twintex_plain"),
                    target_from_normalised(band.gamma_deg, band.median_N_per_m))
    cal_s, cal_cpu = time.perf_counter() - t, time.process_time() - c
    out = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cpus "
                   "(shared with other jobs)",
        "shear_frame": {"sample": "B", "triangles": int(r.mesh.n_tris),
                        "nodes": int(r.mesh.n_nodes), "steps": len(r.gamma_rad) - 1,
                        "gamma_max_deg": 55.0, "newton_iterations": r.newton_iterations,
                        "seconds_warm": sim_s, "cpu_seconds_warm": sim_cpu,
                        "seconds_compile_run": compile_s,
                        "target_s": 20.0, "onset_gamma_deg": math.degrees(r.onset_gamma_rad)
                        if r.onset_gamma_rad is not None else None},
        "calibration": {"case": "Cao 2008 plain median, friction + jam_modulus",
                        "seconds": cal_s, "cpu_seconds": cal_cpu, "iterations": cal.iterations,
                        "target_s": 120.0,
                        "params": cal.params, "rms_N_per_m": cal.rms},
    }
    import os as _os

    load = _os.getloadavg()[0]
    out["load_average_1min"] = load
    print(f"{'benchmark':28s} {'wall s':>9s} {'cpu s':>9s} {'target':>7s}   (load {load:.1f})")
    print(f"{'shear frame 55 deg (warm)':28s} {sim_s:9.2f} {sim_cpu:9.2f} {20.0:7.0f}")
    print(f"{'  compile + 2-step run':28s} {compile_s:9.2f}")
    print(f"{'calibration (cold)':28s} {cal_s:9.2f} {cal_cpu:9.2f} {120.0:7.0f}")
    p = Path(__file__).parent / "results" / "shear_frame.json"
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(out, indent=2))
    return out


PRETENSIONS_N_PER_M = (0.0, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0)
VISIBLE_AMPLITUDE_M = 1e-3
"""Out-of-plane amplitude taken as a visible wrinkle (an assumption: 1 mm on a 400 mm
specimen, what an observer or a camera reports as the onset in a picture-frame test)."""


PUBLISHED = [
    {"source": "Prodromou A.G., Chen J., On the relationship between shear angle and "
               "wrinkling of textile composite preforms, Composites Part A 28 (1997) 491-503",
     "found_via": "search (pages): abstract at boch.sciencegate.app/works/W2094906377",
     "says": "the locking angle used to predict wrinkling is determined experimentally "
             "(picture frame); friction, tow size and spacing relate to it; a pin-joint "
             "lower bound for the locking angle",
     "onset_deg": None},
    {"source": "Mohammed U., Lekakou C., Dong L., Bader M.G., Shear deformation and "
               "micromechanics of woven fabrics, Composites Part A 31 (2000) 299-308",
     "found_via": "search (pages): abstract (paperexplained.cn, scribd S1359835X99000810)",
     "says": "locking shear angles of a loose and a tight plain weave, a twill and a satin "
             "measured in picture-frame and manual shear tests",
     "onset_deg": None},
    {"source": "Chang S.H., Sharma S.B., Sutcliffe M.P.F., Microscopic investigation of tow "
               "geometry of a dry satin weave fabric during deformation, Compos. Sci. "
               "Technol. 63 (2003) 99-111",
     "found_via": "search (pages): c.coek.info",
     "says": "a deliberately misaligned picture-frame specimen puts one tow family in "
             "tension and the other in compression: the frame kinematics builds yarn "
             "tension; lock-up onset differs between test types",
     "onset_deg": None},
    {"source": "J. Compos. Mater. (2021), doi:10.1177/0021998321991625 (0/90 stitched "
               "technical textile, trellis picture frame)",
     "found_via": "search (pages): sage.cnpereading.com",
     "says": "pre-tension raised the shear force but had no effect on the critical shear "
             "angle (a non-crimp fabric, not a glass woven)",
     "onset_deg": None},
    {"source": "Wong Y.W., Pellegrino S., Wrinkled membranes Part I: experiments, J. Mech. "
               "Mater. Struct. 1 (2006) 3-25",
     "found_via": "search (pages): msp.org/jomms/2006/1-1/p02.xhtml",
     "says": "isotropic foils in shear wrinkle at 45 deg to the edges (the tension-field "
             "picture used for the pretension term); not a fabric",
     "onset_deg": None},
]
"""What the search tool found (corpora pages/docs): no citable NUMBER for the wrinkling
onset of a glass plain weave in a picture frame (the Cao 2008 benchmark, Zhu et al. 2007,
Harrison, Lomov, Launay were searched for; their abstracts as stored give no onset
angle)."""


def _visible_onset_deg(gamma_deg, amplitude_m, threshold_m=VISIBLE_AMPLITUDE_M):
    """First angle (deg) at which the amplitude reaches ``threshold_m``, interpolated
    linearly between steps; None if it never does."""
    for i in range(1, len(amplitude_m)):
        a0, a1 = amplitude_m[i - 1], amplitude_m[i]
        if a1 >= threshold_m > a0:
            t = (threshold_m - a0) / (a1 - a0)
            return gamma_deg[i - 1] + t * (gamma_deg[i] - gamma_deg[i - 1])
    return None


def _b_case():
    from jaxtex.fabric import preset
    from jaxtex.scenes import shear_frame as sf
    from jaxtex.unitcell import homogenize, homogenized_dict
    from jaxtex.unitcell import shear as sl

    fab = preset("B")
    h = homogenized_dict(homogenize(fab))
    props = sf.SheetProperties(h["a1111_N_per_m"], h["a2222_N_per_m"], h["a1122_N_per_m"],
                               h["d11_N_m"], h["d22_N_m"], 0.080)
    return sl.shear_law(fab), props


def _cao_case():
    """The Cao 2008 plain Twintex with the friction and jam modulus calibrated on the
    labs' median picture-frame curve (as optimize/validate_cao2008.py does)."""
    import equinox as eqx

    from jaxtex.io.curve import read_cao2008_band
    from jaxtex.scenes import shear_frame as sf
    from jaxtex.unitcell import homogenize, homogenized_dict
    from jaxtex.unitcell import shear as sl
    from optimize.calibrate_friction import calibrate, target_from_normalised
    from optimize.validate_cao2008 import cao2008_fabric

    band = read_cao2008_band()
    plain = cao2008_fabric("twintex_plain")
    cal = calibrate(plain, target_from_normalised(band.gamma_deg, band.median_N_per_m),
                    params=("friction", "jam_modulus"))
    fab = eqx.tree_at(lambda f: f.friction, plain, cal.params["friction"])
    h = homogenized_dict(homogenize(fab))
    props = sf.SheetProperties(h["a1111_N_per_m"], h["a2222_N_per_m"], h["a1122_N_per_m"],
                               h["d11_N_m"], h["d22_N_m"], 0.743)
    return sl.shear_law(fab, jam_modulus=cal.params["jam_modulus"]), props, cal.params


def _curve(sf, law, props, clamping, *, gmax, n_steps, stress_free=False, amp=None):
    import numpy as np

    r = sf.shear_frame(law, props, gamma_max_deg=gmax, n_steps=n_steps, clamping=clamping,
                       stress_free_imperfection=stress_free, imperfection=amp)
    d = r.summary()
    g = np.asarray(r.gamma_rad)
    on = r.onset_gamma_rad
    slope = np.diff(r.force_N) / np.diff(g)
    fslope = np.diff(r.fast_force_N) / np.diff(g)
    mid = 0.5 * (g[1:] + g[:-1])
    lock = r.locking_angle_rad
    post = (mid > (on if on is not None else 0.0)) & (mid < lock)
    d.update({
        "gamma_deg": np.degrees(g).tolist(), "force_N": r.force_N.tolist(),
        "fast_force_N": r.fast_force_N.tolist(), "amplitude_m": r.amplitude_m.tolist(),
        # the plateau as the ratio of the wrinkled sheet's slope to the flat path's
        "post_buckling_slope_ratio": (float(slope[post].mean() / fslope[post].mean())
                                      if post.any() else None),
        "onset_visible_deg": _visible_onset_deg(np.degrees(g).tolist(),
                                                r.amplitude_m.tolist()),
        "visible_amplitude_m": VISIBLE_AMPLITUDE_M,
        "stress_free_imperfection": stress_free,
        "imperfection_m": 1e-4 * 0.4 if amp is None else amp,
    })
    return d


def stages(out_dir=None) -> dict:
    """Onset angles with and without each delaying term; curves; figure (module doc)."""
    from jaxtex.scenes import shear_frame as sf
    from jaxtex.unitcell import shear as sl

    t0 = time.perf_counter()
    res_dir = Path(out_dir) if out_dir else Path(__file__).parent / "results"
    res_dir.mkdir(parents=True, exist_ok=True)
    out = {"machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cpus "
                      "(shared with other jobs: timings loaded)",
           "load_average_1min_start": os.getloadavg()[0],
           "frame_side_m": 0.4, "element_m": 0.4 / 12, "fabrics": {},
           "published_observations": PUBLISHED,
           "published_onset_numbers_found": False}
    law_b, props_b = _b_case()
    law_c, props_c, cal = _cao_case()
    for name, law, props, gmax in (("B", law_b, props_b, 55.0),
                                   ("cao2008_plain", law_c, props_c, 60.0)):
        kc = sf.clamped_rotation_stiffness(props, 0.4 / 12)
        rec = {"locking_angle_deg": math.degrees(float(sl.locking_angle(law))),
               "a1111_N_per_m": props.a1111, "a1212_N_per_m": float(law.a1212),
               "d11_N_m": props.d11, "clamped_rotation_stiffness_N": kc,
               "onset_linear_buckling_deg": []}
        if name != "B":
            rec["calibration"] = cal
        for n0 in PRETENSIONS_N_PER_M:
            for k, edge in ((0.0, "simply_supported"), (kc, "clamped")):
                t = time.perf_counter()
                g = sf.onset_angle(law, props, gamma_max_deg=gmax, n=int(gmax) + 1,
                                   clamping=sf.FrameClamping(k, n0))
                rec["onset_linear_buckling_deg"].append(
                    {"pretension_N_per_m": n0, "edges": edge,
                     "onset_deg": None if g is None else math.degrees(g),
                     "seconds": time.perf_counter() - t})
        print(f"\n{name}: linear-buckling onset (deg) vs clamping pretension, lock "
              f"{rec['locking_angle_deg']:.1f} deg")
        print(f"{'N0 N/m':>8s} {'simply':>9s} {'clamped':>9s}")
        ons = rec["onset_linear_buckling_deg"]
        for i in range(0, len(ons), 2):
            a, b = (float("nan") if o["onset_deg"] is None else o["onset_deg"]
                    for o in ons[i:i + 2])
            print(f"{ons[i]['pretension_N_per_m']:8.0f} {a:9.4f} {b:9.4f}")
        curves = {}
        steps = int(round(gmax / 2.5))
        curves["present"] = _curve(sf, law, props, None, gmax=gmax, n_steps=steps)
        curves["clamped"] = _curve(sf, law, props, sf.FrameClamping(kc, 0.0), gmax=gmax,
                                   n_steps=steps)
        for n0 in (30.0, 100.0):
            curves[f"clamped_pretension_{n0:g}"] = _curve(
                sf, law, props, sf.FrameClamping(kc, n0), gmax=gmax, n_steps=steps)
        # imperfection: amplitude x10, and a stress-free seed, tension-free and tensioned
        for n0 in (0.0, 30.0):
            for amp, free in ((4e-4, False), (4e-4, True)):
                curves[f"imperfection_{amp:g}_{'stress_free' if free else 'perturbation'}"
                       f"_pretension_{n0:g}"] = _curve(
                    sf, law, props, sf.FrameClamping(kc if n0 else 0.0, n0), gmax=20.0,
                    n_steps=8, stress_free=free, amp=amp)
        rec["curves"] = curves
        print(f"{'curve':48s} {'onset eig':>9s} {'growth':>8s} {'1 mm':>8s} {'F_max N':>9s} "
              f"{'slope ratio':>11s} {'s':>6s}")
        for k, c in curves.items():
            def f(v, fmt="9.2f"):
                return format(v, fmt) if v is not None else "     None"
            print(f"{k:48s} {f(c['onset_gamma_deg'])} {f(c['onset_gamma_growth_deg'], '8.2f')} "
                  f"{f(c['onset_visible_deg'], '8.2f')} "
                  f"{c['force_max_N']:9.2f} {f(c['post_buckling_slope_ratio'], '11.3f')} "
                  f"{c['seconds']:6.1f}")
        out["fabrics"][name] = rec
    out["seconds_total"] = time.perf_counter() - t0
    out["load_average_1min_end"] = os.getloadavg()[0]
    (res_dir / "shear_frame_stages.json").write_text(json.dumps(out, indent=2))
    _stages_figure(out, res_dir / "shear_frame_stages.png")
    return out


def _stages_figure(out, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    names = list(out["fabrics"])
    fig, axes = plt.subplots(1, len(names), figsize=(6.5 * len(names), 4.8), squeeze=False)
    styles = {"present": ("0.5", "present model (positions held)"),
              "clamped": ("k", "clamped edges"),
              "clamped_pretension_30": ("tab:blue", "clamped + pretension 30 N/m"),
              "clamped_pretension_100": ("tab:red", "clamped + pretension 100 N/m")}
    for ax, name in zip(axes[0], names, strict=True):
        rec = out["fabrics"][name]
        ax2 = ax.twinx()
        fast = rec["curves"]["present"]
        ax.plot(fast["gamma_deg"], fast["fast_force_N"], "k:", lw=1,
                label="homogeneous (flat) path")
        for key, (col, lab) in styles.items():
            c = rec["curves"][key]
            ax.plot(c["gamma_deg"], c["force_N"], "-", color=col, lw=1.8, label=lab)
            ax2.plot(c["gamma_deg"], np.asarray(c["amplitude_m"]) * 1e3, "--", color=col,
                     lw=1)
            if key == "clamped_pretension_100":
                shade = {"pre_buckling": "0.93", "post_buckling": "#fde0c5",
                         "locking": "#f4b6b6"}
                for st in c["stages"]:
                    ax.axvspan(st["gamma_from_deg"], st["gamma_to_deg"],
                               color=shade[st["stage"]], alpha=0.5, lw=0)
                    ax.text(0.5 * (st["gamma_from_deg"] + st["gamma_to_deg"]), 0.99,
                            st["stage"].replace("_", "-"), transform=ax.get_xaxis_transform(),
                            ha="center", va="top", fontsize=7)
        ax.set_xlabel("shear angle (deg)")
        ax.set_ylabel("crosshead force (N)")
        ax2.set_ylabel("out-of-plane amplitude (mm, dashed)")
        ax.set_title(f"{name}: 400 mm frame, 12x12 sheet; stages of the 100 N/m curve",
                     fontsize=9)
        ax.legend(loc="center left", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    import sys

    if "--stages" not in sys.argv[1:]:
        main()
    if "--timing" not in sys.argv[1:]:
        stages()
