"""Benchmark: the persistent compilation cache (jaxtex.compile_cache) on the seed drape.

Runs ``jaxtex drape --sample A --mold punch_die --element 10mm --quiet --no-vtu`` N times
(default 2), each in a fresh subprocess of this interpreter, all against one new, empty
temporary cache directory (``JAXTEX_CACHE_DIR``): run 1 compiles and fills the cache, later
runs load the compiled kernels from it. Tracing and lowering to StableHLO still run in
every process, so the second run's compile time does not drop to zero.

Reads ``compile_seconds`` and ``solve_seconds`` from each run's summary.json, prints a
table (run, compile_seconds, solve_seconds, wall seconds of the subprocess) and writes
benchmarks/results/compile_cache.json.

    python benchmarks/bench_compile.py [--runs N] [--element 10mm] [--baseline]

``--baseline`` adds a first run with the cache off (``JAXTEX_CACHE_DIR=off``). The CLI is
run as ``python -m jaxtex`` from the repository root, so the source tree next to this
file is what is measured.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

_DROP = ("JAX_COMPILATION_CACHE_DIR", "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS",
         "JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "JAX_LOG_COMPILES",
         "JAX_EXPLAIN_CACHE_MISSES")


def _cache_stats(path: str) -> tuple[int, int]:
    if not os.path.isdir(path):
        return 0, 0
    names = [n for n in os.listdir(path) if n.endswith("-cache")]
    return len(names), sum(os.path.getsize(os.path.join(path, n)) for n in names)


def _git(*args: str) -> str | None:
    try:
        r = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                           timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None
    return r.stdout.strip() if r.returncode == 0 else None


def run_once(label: str, cache_dir: str, out_dir: str, cli_args: list[str]) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in _DROP}
    env["JAXTEX_CACHE_DIR"] = cache_dir
    cmd = [sys.executable, "-m", "jaxtex", "drape", *cli_args, "--out", out_dir, "--quiet",
           "--no-vtu"]
    load = os.getloadavg()
    t = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if proc.returncode != 0:
        sys.stderr.write(proc.stdout + proc.stderr)
        raise SystemExit(f"run {label} failed with exit status {proc.returncode}")
    with open(os.path.join(out_dir, "summary.json")) as fh:
        summary = json.load(fh)
    n_files, n_bytes = _cache_stats(cache_dir)
    return dict(run=label, cache="off" if cache_dir == "off" else "on",
                compile_seconds=summary["compile_seconds"],
                solve_seconds=summary["solve_seconds"], summary_seconds=summary["seconds"],
                wall_seconds=wall, status=summary.get("status"),
                cache_entries_after=n_files, cache_bytes_after=n_bytes,
                load_average_before=load)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=2, help="runs against one cache (default 2)")
    ap.add_argument("--sample", default="A")
    ap.add_argument("--mold", default="punch_die")
    ap.add_argument("--element", default="10mm")
    ap.add_argument("--baseline", action="store_true",
                    help="one more run first, with the cache off")
    ap.add_argument("--out", default=os.path.join(ROOT, "benchmarks", "results",
                                                  "compile_cache.json"))
    args = ap.parse_args(argv)
    cli_args = ["--sample", args.sample, "--mold", args.mold, "--element", args.element]
    rows = []
    with tempfile.TemporaryDirectory(prefix="jaxtex-bench-compile-") as tmp:
        cache_dir = os.path.join(tmp, "cache")
        plan = [("off", "off")] if args.baseline else []
        plan += [(str(i), cache_dir) for i in range(1, args.runs + 1)]
        for label, cdir in plan:
            r = run_once(label, cdir, os.path.join(tmp, f"run_{label}"), cli_args)
            rows.append(r)
            print(f"run {label} (cache {r['cache']}): compile {r['compile_seconds']:.2f} s, "
                  f"solve {r['solve_seconds']:.2f} s, wall {r['wall_seconds']:.2f} s",
                  flush=True)
    print(f"\n{'run':>4s} {'cache':>5s} {'compile_seconds':>16s} {'solve_seconds':>14s} "
          f"{'wall seconds':>13s} {'entries':>8s}")
    for r in rows:
        print(f"{r['run']:>4s} {r['cache']:>5s} {r['compile_seconds']:16.2f} "
              f"{r['solve_seconds']:14.2f} {r['wall_seconds']:13.2f} "
              f"{r['cache_entries_after']:8d}")
    import jax

    from jaxtex import compile_cache

    commit = _git("rev-parse", "HEAD")
    dirty = None if commit is None else bool(
        _git("status", "--porcelain", "--untracked-files=no"))
    out = dict(command="jaxtex drape " + " ".join(cli_args) + " --quiet --no-vtu",
               min_compile_time_secs=compile_cache.MIN_COMPILE_TIME_S,
               machine=platform.processor() or platform.machine(), cpus=os.cpu_count(),
               jax=jax.__version__, python=platform.python_version(),
               source=ROOT, git_commit=commit, git_dirty=dirty,
               load_average_after=os.getloadavg(), results=rows)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as fh:
        json.dump(out, fh, indent=2)
    print("wrote", args.out)


if __name__ == "__main__":
    main()
