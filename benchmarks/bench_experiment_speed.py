"""Solve time and peak memory of the experiment-preset drape of sample A (issue 10's
performance targets): 450 mm, 100 mm stroke into the punch and die.

    python benchmarks/bench_experiment_speed.py [--element 10mm] [--repeats 3]
        [--no-contact-pair] [--profile] [--max-seconds S] [--tag NAME]
        [--sample A] [--hessian auto|shifted|projected] [--reuse-factor K]

Every run is a fresh subprocess (its own peak RSS, ``resource.getrusage``; the kernel
and compilation caches warm from earlier runs): the drape as ``jaxtex drape --sample A
--element E`` builds it, solved by ``solve_drape``; the solve time is after compilation
(``DrapeResult.timings['solve_s']``). ``--no-contact-pair`` adds the same drape with
self-contact off (``--self-contact 0``) right after the first unprofiled repeat, so the
cost of self-contact is the ratio of two runs of one invocation. ``--profile`` runs the
first repeat under cProfile and writes the breakdown to
benchmarks/results/profile_experiment.json (its solve time is reported but left out of
the median). ``--max-seconds`` stops a run
after that solve time (the states so far are kept; status ``interrupted``): peak
memory and the rate of a run that would outlast the session.

Writes benchmarks/results/experiment_speed.json (runs so far, after every run) and prints
a table. The machine is shared: say how loaded it was (``os.getloadavg`` is recorded).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")


def _child(a) -> int:
    """One drape in this process; its record as JSON into ``a.child``."""
    import cProfile
    import resource

    from jaxtex.cli import build_parser
    from jaxtex.cli.drape import scene_inputs
    from jaxtex.metrics.outline import median_azimuth_change_deg
    from jaxtex.metrics.wrinkles import wrinkle_metrics
    from jaxtex.scenes.drape import DrapeOptions, drape_scene, solve_drape

    argv = ["drape", "--sample", a.sample, "--element", a.element, "--out", "unused"]
    if a.no_self_contact:
        argv += ["--self-contact", "0"]
    if a.side:  # a smaller specimen: smoke runs of this script only
        argv += ["--side", a.side, "--stroke", a.stroke]
    d = scene_inputs(build_parser().parse_args(argv))
    scene = drape_scene(d["fabric"], d["process"], d["mold"], **d["scene_kw"])
    t_stop = None if a.max_seconds is None else time.perf_counter() + a.max_seconds

    t0 = time.perf_counter()

    def stop(k, x, st):
        # progress after every accepted step: what is known if the run is killed
        with open(a.child + ".progress", "w") as fh:
            json.dump(dict(element=a.element, steps=k + 1, t=st["t"], stage=st["stage"],
                           newton_iterations=st["newton_iterations"],
                           seconds_since_start=time.perf_counter() - t0,
                           peak_rss_MiB=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
                           / 1024.0, loadavg=os.getloadavg()), fh)
        if t_stop is not None and time.perf_counter() > t_stop:
            raise KeyboardInterrupt  # solve_drape keeps the states so far

    prof = cProfile.Profile() if a.profile_out else None
    load0 = os.getloadavg()
    if prof is not None:
        prof.enable()
    res = solve_drape(scene, DrapeOptions(progress=False, callback=stop, hessian=a.hessian,
                                                  reuse_factor=a.reuse_factor))
    if prof is not None:
        prof.disable()
        prof.dump_stats(a.profile_out)
    import numpy as np

    final = res.final
    wm = wrinkle_metrics(final, res.mold, t=float(res.loads[-1]),
                         element_m=res.settings["h_m"]) if len(res.states) else {}
    hc = res.host_terms[0] if res.host_terms else None
    rec = dict(
        sample=a.sample, hessian=res.settings["hessian"], reuse_factor=a.reuse_factor,
        element=a.element, self_contact=not a.no_self_contact, status=res.status,
        solve_s=res.timings["solve_s"], compile_s=res.timings["compile_s"],
        newton_iterations=int(sum(s["newton_iterations"] for s in res.step_stats)),
        factorizations=int(sum(s["factorizations"] for s in res.step_stats)),
        reused_iterations=int(sum(s.get("reused_iterations", 0) for s in res.step_stats)),
        steps=len(res.step_stats), stroke_reached_m=float(res.stroke_m[-1]),
        nodes=int(scene.mesh.n_nodes), elements=int(scene.mesh.n_tris),
        peak_rss_MiB=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        loadavg_start=load0, loadavg_end=os.getloadavg(), profiled=prof is not None,
        fold_count=wm.get("fold_count"), max_fold_amplitude_m=wm.get("max_fold_amplitude_m"),
        rotation_about_axis_deg=float(median_azimuth_change_deg(np.asarray(res.x0), final)),
        self_intersecting_triangle_pairs=None if hc is None
        else int(len(hc.intersecting_pairs(final))),
        final_energy_J=float(res.step_stats[-1]["energy_J"]), cpu=_cpu())
    if a.states_out:
        np.save(a.states_out, final)
    with open(a.child, "w") as fh:
        json.dump(rec, fh)
    return 0


def _cpu() -> str:
    """The CPU model and whether it has AVX-512: timings of different days are comparable
    only on the same CPU (the same code took 120 s on one and 82 s on another)."""
    try:
        with open("/proc/cpuinfo") as fh:
            lines = fh.read().splitlines()
    except OSError:
        return "unknown"
    name = next((ln.split(":", 1)[1].strip() for ln in lines
                 if ln.startswith("model name")), "unknown")
    flags = next((ln.split(":", 1)[1].split() for ln in lines if ln.startswith("flags")), [])
    return f"{name}, {os.cpu_count()} cores{', AVX-512' if 'avx512f' in flags else ''}"


def profile_breakdown(path: str) -> dict:
    """Seconds (cumulative, from a cProfile dump) of the parts of a drape's solve."""
    import pstats

    st = pstats.Stats(path).stats  # {(file, line, name): (cc, nc, tt, ct, callers)}

    def cum(file_end, name, total=False):
        v = [(s[1], s[3] if not total else s[2]) for k, s in st.items()
             if k[0].endswith(file_end) and k[2] == name]
        return (sum(c for c, _ in v), sum(t for _, t in v))

    parts = {
        "Hessian assembly (element terms, assemble_pair_blocks)":
            cum("solve/sparse.py", "assemble_pair_blocks"),
        "host Hessian into the union pattern (UnionPattern.add)":
            cum("solve/host_terms.py", "add"),
        "factorisations (SymmetricSolver.factor)": cum("solve/linsolve.py", "factor"),
        "symbolic analyses (SymmetricSolver.__init__)": cum("solve/linsolve.py", "__init__"),
        "line search (cumulative)": cum("solve/newton.py", "line_search"),
        "energy evaluations (line search)": cum("solve/newton.py", "energy"),
        "energy + gradient (eg)": cum("solve/newton.py", "eg"),
        "IPC CCD step bound": cum("sheet/ipc_contact.py", "step_bound"),
        "IPC collision set builds": cum("sheet/ipc_contact.py", "collisions"),
        "IPC energy": cum("sheet/ipc_contact.py", "energy"),
        "IPC Hessian": cum("sheet/ipc_contact.py", "hessian"),
        "kernel calls (kernel_cache.call)": cum("jaxtex/kernel_cache.py", "call"),
        "bound kernel calls (kernel_cache.bound)": cum("jaxtex/kernel_cache.py", "bound"),
        "minimize (all)": cum("solve/newton.py", "minimize"),
    }
    return {k: {"calls": int(c), "seconds": round(float(t), 2)} for k, (c, t) in parts.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--element", default="10mm")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-contact-pair", action="store_true")
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--max-seconds", type=float, default=None)
    ap.add_argument("--tag", default="")
    ap.add_argument("--sample", default="A")
    ap.add_argument("--hessian", default="auto", help="Newton Hessian policy")
    ap.add_argument("--reuse-factor", type=int, default=0,
                    help="Newton iterations that may reuse the last factorisation")
    ap.add_argument("--out", default=os.path.join(RESULTS, "experiment_speed.json"))
    ap.add_argument("--side", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--stroke", default="20mm", help=argparse.SUPPRESS)
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--no-self-contact", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--profile-out", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--states-out", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        return _child(a)
    plan = [dict(self_contact=True, profile=a.profile and i == 0) for i in range(a.repeats)]
    if a.no_contact_pair:  # next to the first unprofiled repeat (similar machine load)
        plan.insert(min(2 if a.profile else 1, len(plan)), dict(self_contact=False,
                                                                profile=False))
    old = json.load(open(a.out)) if os.path.exists(a.out) else {"runs": []}
    runs = old["runs"]
    tmp = os.path.join(RESULTS, ".bench_experiment_speed")
    os.makedirs(tmp, exist_ok=True)
    for i, p in enumerate(plan):
        rec_path = os.path.join(tmp, f"run_{a.tag}{a.element}_{i}.json")
        cmd = [sys.executable, __file__, "--child", rec_path, "--element", a.element,
               "--sample", a.sample, "--hessian", a.hessian,
               "--reuse-factor", str(a.reuse_factor),
               "--states-out", os.path.join(tmp, f"final_{a.tag or 'run'}{i}.npy")]
        if not p["self_contact"]:
            cmd.append("--no-self-contact")
        if p["profile"]:
            cmd += ["--profile-out", os.path.join(tmp, f"profile_{a.tag}.prof")]
        if a.max_seconds is not None:
            cmd += ["--max-seconds", str(a.max_seconds)]
        if a.side:
            cmd += ["--side", a.side, "--stroke", a.stroke]
        print(f"run {i}: {a.element} self_contact={p['self_contact']} "
              f"profile={p['profile']} ...", flush=True)
        subprocess.run(cmd, check=True)
        rec = json.load(open(rec_path))
        rec.update(tag=a.tag, started=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
        runs.append(rec)
        if p["profile"]:
            _write_profile(rec, os.path.join(tmp, f"profile_{a.tag}.prof"),
                           os.path.join(os.path.dirname(a.out), "profile_experiment.json"),
                           a.tag)
        _write(a.out, runs)
    _table(runs)
    return 0


def _write_profile(rec, prof_path, out, tag):
    doc = json.load(open(out)) if os.path.exists(out) else {}
    # one entry per tagged invocation: earlier profiles are kept
    doc[f"profile_{tag}" if tag else "after_issue10_speed"] = dict(
        command=f"benchmarks/bench_experiment_speed.py --profile (sample A, 450 mm, 100 mm "
                f"stroke, {rec['element']}, experiment preset) under cProfile",
        machine="2-core CPU (load average recorded)",
        loadavg_start=rec["loadavg_start"], loadavg_end=rec["loadavg_end"],
        solve_s=rec["solve_s"], newton_iterations=rec["newton_iterations"],
        factorizations=rec["factorizations"], parts=profile_breakdown(prof_path))
    with open(out, "w") as fh:
        json.dump(doc, fh, indent=1)


def _policy(run) -> str:
    """The Newton policy of a run: its Hessian policy, '+reuseK' with factor reuse."""
    k = run.get("reuse_factor") or 0
    return (run.get("hessian") or "auto") + (f"_reuse{k}" if k else "")


def _write(path, runs):
    import numpy as np

    # one entry per invocation tag: runs of different days ran on different CPUs
    summary = {}
    groups = {}
    for r in runs:
        if not r["profiled"] and r["status"] == "completed":
            sc = "self_contact" if r["self_contact"] else "no_self_contact"
            pol = _policy(r)
            key = f"{r.get('tag') or 'untagged'}/{r['element']}_{sc}" + (
                "" if pol == "auto" else f"_{pol}")
            groups.setdefault(key, []).append(r["solve_s"])
    for key, t in groups.items():
        summary[key] = dict(median_solve_s=float(np.median(t)), n=len(t))
    with open(path, "w") as fh:
        json.dump({"machine": "2-core CPU shared with 3-4 other jobs (timings loaded; "
                              "load averages recorded per run)",
                   "summary": summary, "runs": runs}, fh, indent=1)


def _table(runs):
    hdr = ("element", "contact", "status", "solve s", "iters", "peak MiB", "folds",
           "amp mm", "load")
    print(" ".join(f"{h:>10}" for h in hdr))
    for r in runs:
        amp = r["max_fold_amplitude_m"]
        print(" ".join(f"{v:>10}" for v in (
            r["element"], "on" if r["self_contact"] else "off", r["status"][:10],
            f"{r['solve_s']:.0f}", r["newton_iterations"], f"{r['peak_rss_MiB']:.0f}",
            r["fold_count"], "-" if amp is None else f"{amp * 1e3:.1f}",
            f"{r['loadavg_start'][0]:.1f}")))


if __name__ == "__main__":
    raise SystemExit(main())
