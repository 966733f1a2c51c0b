"""Sweeps and ensembles (optimize/sweep.py, optimize/ensemble.py, jaxtex sweep/ensemble).

The reference for every parallel run is an independent run of the same points: one
local worker (the ensemble CLI), two local workers, a two-process Dask LocalCluster must
give bit-identical summaries (wall-clock times aside); a rerun must run nothing (counted,
and the records' files untouched); the sharded homogenisation batch must equal the
unsharded one and a per-point loop of homogenize. The drape is the smallest the CLI
takes: a 60 mm square at 10 mm on a ball rising 4 mm, 2 steps.
"""

import json
import os
import statistics as pystats
import subprocess
import sys
import textwrap

import pytest

from jaxtex.cli import main
from optimize.sweep import (
    SINGLE_THREAD_ENV,
    drape_argv,
    options_from_argv,
    run_sweep,
    strip_timings,
)

SMALL = {"sample": "A", "mold": "sphere", "side": "60mm", "element": "10mm",
         "stroke": "4mm", "steps": "2", "no-vtu": True}
SEEDS = (0, 1)


def _physics(rec):
    """A record without timings or runner bookkeeping: the drape's own result."""
    return strip_timings({k: v for k, v in rec.items() if k not in ("sweep", "post")})


@pytest.fixture(scope="module")
def one_worker(tmp_path_factory):
    """The ensemble CLI with one worker over SEEDS: (out dir, ensemble.json)."""
    out = tmp_path_factory.mktemp("ensemble")
    rc = main(["ensemble", *drape_argv(SMALL), "--seeds", str(len(SEEDS)), "--out", str(out),
               "--quiet"])
    assert rc == 0
    with open(out / "ensemble.json") as fh:
        return out, json.load(fh)


def _member(out, seed):
    with open(out / f"seed_{seed:04d}" / "summary.json") as fh:
        return json.load(fh)


def test_ensemble_statistics_and_resume(one_worker, capsys):
    out, rep = one_worker
    assert rep["completed"] == len(SEEDS) and rep["failed"] == 0 and rep["ran"] == len(SEEDS)
    recs = [_member(out, s) for s in SEEDS]
    assert [r["settings"]["seed"] for r in recs] == list(SEEDS)
    for r in recs:  # each worker ran single-threaded
        assert r["sweep"]["xla_flags"] == SINGLE_THREAD_ENV["XLA_FLAGS"]
    for s, r in zip(SEEDS, recs, strict=True):  # a progress line per load step in its log
        log = (out / f"seed_{s:04d}" / "drape.log").read_text().splitlines()
        lines = [ln for ln in log if ln.startswith("step ")]
        assert len(lines) == r["steps"] and lines[-1].startswith(f"step {r['steps']}: ")
    # the statistics against the members' own summary.json, recomputed here
    for key in ("fold_count", "max_fold_amplitude_m"):
        vals = [float(r[key]) for r in recs]
        st = rep["statistics"][key]
        assert st["n"] == len(SEEDS)
        assert st["mean"] == pytest.approx(pystats.fmean(vals), rel=1e-12, abs=1e-15)
        assert st["sd"] == pytest.approx(pystats.stdev(vals), rel=1e-12, abs=1e-15)
        assert st["se"] == pytest.approx(pystats.stdev(vals) / len(vals) ** 0.5, abs=1e-15)
    # a rerun runs nothing and leaves every record untouched
    stamps = [os.stat(out / f"seed_{s:04d}" / "summary.json").st_mtime_ns for s in SEEDS]
    capsys.readouterr()
    assert main(["ensemble", *drape_argv(SMALL), "--seeds", str(len(SEEDS)), "--out",
                 str(out), "--quiet"]) == 0
    assert "0 run, 2 already done" in capsys.readouterr().out
    with open(out / "ensemble.json") as fh:
        again = json.load(fh)
    assert again["ran"] == 0 and again["skipped"] == len(SEEDS)
    assert again["statistics"] == rep["statistics"]
    assert stamps == [os.stat(out / f"seed_{s:04d}" / "summary.json").st_mtime_ns
                      for s in SEEDS]


def test_ensemble_report_only_counts_the_members_done(one_worker, tmp_path, capsys):
    # an ensemble that outlasts a session: --report-only runs nothing and reports the
    # members done so far (here seeds 0 and 1 of 0-2); members of other options do not
    # count (a 5 mm stroke against the 4 mm ones on disk)
    out, rep = one_worker
    import shutil

    shutil.copytree(out / "seed_0000", tmp_path / "seed_0000")
    shutil.copytree(out / "seed_0001", tmp_path / "seed_0001")
    capsys.readouterr()
    rc = main(["ensemble", *drape_argv({**SMALL, "stroke": "5mm"}), "--seeds", "1",
               "--out", str(tmp_path), "--report-only", "--quiet"])
    with open(tmp_path / "ensemble.json") as fh:
        assert json.load(fh)["completed"] == 0 and rc == 1
    rc = main(["ensemble", *drape_argv(SMALL), "--seeds", "3", "--out", str(tmp_path),
               "--report-only", "--quiet"])
    assert rc == 1  # not every member is done
    with open(tmp_path / "ensemble.json") as fh:
        part = json.load(fh)
    assert [m["status"] for m in part["members"]] == ["completed", "completed", "not run"]
    assert part["ran"] == 0 and part["completed"] == 2
    assert part["statistics"] == rep["statistics"]
    assert not (tmp_path / "seed_0002").exists()


def test_two_workers_failed_point_and_resume(one_worker, tmp_path):
    """Two workers, a point that fails in the middle: the others complete and equal the
    one-worker runs bit for bit; the failure is recorded; a rerun runs nothing."""
    out1, _ = one_worker
    points = [{**SMALL, "seed": 0}, {**SMALL, "sample": "Z", "seed": 0}, {**SMALL, "seed": 1}]
    res = run_sweep(points, tmp_path, workers=2, progress=False)
    assert sorted(res.ran) == [0, 1, 2] and res.failed == [1]
    bad = res.records[1]["sweep"]
    assert bad["status"] == "error" and "'Z'" in bad["error"] and "\n" not in bad["error"]
    for i, seed in ((0, 0), (2, 1)):
        assert res.records[i]["sweep"]["status"] == "completed"
        assert _physics(res.records[i]) == _physics(_member(out1, seed))
    index = json.load(open(tmp_path / "sweep.json"))["points"]
    assert [p["status"] for p in index] == ["completed", "error", "completed"]
    stamps = [os.stat(f / "summary.json").st_mtime_ns for f in res.folders]
    again = run_sweep(points, tmp_path, workers=2, progress=False)
    assert again.ran == [] and again.skipped == [0, 1, 2] and again.failed == [1]
    assert stamps == [os.stat(f / "summary.json").st_mtime_ns for f in res.folders]


def test_dask_local_cluster_equals_local_pool(one_worker, tmp_path):
    distributed = pytest.importorskip("distributed")
    out1, _ = one_worker
    points = [{**SMALL, "seed": s} for s in SEEDS]
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        res = run_sweep(points, tmp_path, scheduler=cluster.scheduler_address,
                        progress=False)
    assert sorted(res.ran) == [0, 1] and res.failed == []
    for i, seed in enumerate(SEEDS):
        assert res.records[i]["sweep"]["xla_flags"] == SINGLE_THREAD_ENV["XLA_FLAGS"]
        assert _physics(res.records[i]) == _physics(_member(out1, seed))


_SHARDED = textwrap.dedent("""
    import json, jax, numpy as np, equinox as eqx
    from jaxtex.fabric import preset
    from jaxtex.unitcell.homogenize import homogenize
    from optimize.sweep import homogenize_sweep
    f = preset("A")
    pts = {"fabric.friction": [0.05, 0.2, 0.35, 0.5, 0.65],
           "fabric.warp.density_per_m": list(float(f.warp.density_per_m) * np.array(
               [0.9, 1.0, 1.1, 0.95, 1.05]))}
    sharded = homogenize_sweep(f, pts)
    single = homogenize_sweep(f, pts, devices=jax.devices()[:1])
    loop = np.stack([np.asarray(homogenize(eqx.tree_at(
        lambda s: (s.friction, s.warp.density_per_m), f, (mu, d))).A)
        for mu, d in zip(*pts.values())])
    scale = np.abs(loop).max()
    spread = max(np.abs(loop[i] - loop[j]).max() for i in range(5) for j in range(i))
    print(json.dumps({"devices": jax.device_count(), "used": sharded["devices"],
                      "shape": list(sharded["A"].shape),
                      "vs_single": float(np.abs(sharded["A"] - single["A"]).max() / scale),
                      "vs_single_D": float(np.abs(sharded["D"] - single["D"]).max()
                                           / np.abs(single["D"]).max()),
                      "vs_loop": float(np.abs(sharded["A"] - loop).max() / scale),
                      "spread": float(spread / scale)}))
""")


def test_sharded_homogenize_equals_unsharded():
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2")
    p = subprocess.run([sys.executable, "-c", _SHARDED], env=env, capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    r = json.loads(p.stdout.strip().splitlines()[-1])
    assert r["devices"] == 2 and r["used"] == 2 and r["shape"] == [5, 2, 2, 2, 2]
    # the points differ by percent; the batches agree to float64 round-off (different
    # batch shapes per device vectorise differently, so not bit for bit)
    assert r["spread"] > 1e-3
    assert r["vs_single"] < 1e-13 and r["vs_single_D"] < 1e-13 and r["vs_loop"] < 1e-13


@pytest.mark.parametrize("spec, words", [
    ('[base]\nsample = "A"\n[[points]]\nbogus = 1\n', ["point 0", "--bogus"]),
    ('[base]\nsample = "A"\n[[points]]\nelement = "five"\n', ["point 0", "--element"]),
    ('[base]\nout = "x"\n[[points]]\nseed = 1\n', ["point 0", "--out"]),
    ('[grid]\nseed = 3\n', ["grid axis", "seed"]),
    ('[sweep]\nseed = 3\n', ["unknown key", "sweep"]),
    ('[grid\n', ["not valid TOML"]),
])
def test_bad_spec_one_line(tmp_path, capsys, spec, words):
    (tmp_path / "s.toml").write_text(spec)
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("jaxtex: error:") and err.count("\n") == 1
    for w in words:
        assert w in err
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


@pytest.mark.parametrize("argv, word", [
    (["--seeds", "2", "--seed", "3"], "--seed"),
    (["--seeds", "0"], "--seeds"),
    (["--seeds", "2", "--workers", "0"], "--workers"),
    (["--seeds", "2", "--element", "five"], "--element"),
    (["--seeds", "2", "--nonsense", "1"], "--nonsense"),
])
def test_bad_ensemble_one_line(tmp_path, capsys, argv, word):
    assert main(["ensemble", *argv, "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("jaxtex: error:") and err.count("\n") == 1 and word in err


def test_unknown_option_still_refused_elsewhere(capsys):
    assert main(["samples", "--nonsense"]) == 2
    err = capsys.readouterr().err
    assert "unrecognized arguments: --nonsense" in err and err.count("\n") == 1


def test_point_options_round_trip():
    point = {"sample": "A", "cut_angle": -5, "dynamic": True, "quiet": False,
             "perturb": ["friction=2", "modulus=0.5"]}
    argv = drape_argv(point)
    assert argv == ["--sample", "A", "--cut-angle", "-5", "--dynamic", "--perturb",
                    "friction=2", "--perturb", "modulus=0.5"]
    assert drape_argv(options_from_argv(argv)) == argv


@pytest.mark.parametrize("n_folds, h", [(12, 0.004), (20, 0.002)])
def test_member_spectrum_of_known_flange_folds(tmp_path, n_folds, h):
    """A formed state with n sinusoidal folds of amplitude h standing on the die flange
    (punch_die): the ensemble's flange fold number and amplitude are n and h within 5%."""
    import numpy as np

    from jaxtex.io.states import save_states
    from optimize.ensemble import member_spectrum
    from optimize.sweep import check_point

    g = np.linspace(-0.25, 0.25, 101)
    X = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    k = np.arange(100)
    i, j = (a.ravel() for a in np.meshgrid(k, k, indexing="ij"))
    n0 = i * 101 + j
    tris = np.concatenate([np.stack([n0, n0 + 101, n0 + 102], 1),
                           np.stack([n0, n0 + 102, n0 + 1], 1)])
    r, t = np.hypot(X[:, 0], X[:, 1]), np.arctan2(X[:, 1], X[:, 0])
    z = np.where(r >= 0.103, h * (1 + np.sin(n_folds * t)), 0.0)
    x = np.column_stack([X, z])
    save_states(tmp_path / "states.npz", X, tris, x[None], np.ones(1))
    s = member_spectrum(str(tmp_path), check_point(["--mold", "punch_die"]))
    assert s["spectrum_fold_number_flange"] == pytest.approx(n_folds, rel=0.05)
    assert s["spectrum_amplitude_flange_m"] == pytest.approx(h, rel=0.05)
    assert len(s["ring_radii_flange_m"]) >= 2  # an average over rings, not one


def test_spec_grid_and_points(tmp_path):
    from optimize.sweep import load_spec

    (tmp_path / "s.toml").write_text('[base]\nsample = "A"\nelement = "10mm"\n'
                                     '[grid]\ncut-angle = [0, 10]\nseed = [0, 1, 2]\n'
                                     '[[points]]\nsample = "B"\nseed = 7\n')
    pts = load_spec(tmp_path / "s.toml")
    assert len(pts) == 2 * 3 + 1
    assert pts[0] == {"sample": "A", "element": "10mm", "cut-angle": 0, "seed": 0}
    assert pts[5] == {"sample": "A", "element": "10mm", "cut-angle": 10, "seed": 2}
    assert pts[6] == {"sample": "B", "element": "10mm", "seed": 7}
    (tmp_path / "s.json").write_text(json.dumps({"points": pts}))
    assert load_spec(tmp_path / "s.json") == pts
