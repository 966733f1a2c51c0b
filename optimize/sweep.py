"""Sweeps over jaxtex inputs: homogenisation batches on JAX devices, drapes as resumable
batches of independent runs in parallel processes (local pool or Dask distributed).

**Homogenisation sweeps** (:func:`homogenize_sweep`): the unit-cell homogenisation of one
:class:`~jaxtex.fabric.spec.FabricSpec` with some of its float leaves replaced per point,
as one ``jax.vmap`` batch. Inputs are named by the dotted paths of the differentiable
chain (:mod:`jaxtex.gradcheck`): ``fabric.friction``, ``fabric.warp.density_per_m``,
``fabric.weft.semi_width_m``, ... (any float leaf of the FabricSpec, SI units). The
batch is padded to a multiple of the device count and sharded over a 1-D mesh of all
devices (``jax.sharding.NamedSharding``; each device computes its own shard); on one CPU
that is one device, with
``XLA_FLAGS=--xla_force_host_platform_device_count=N`` or on N accelerators it is N.

**Drape sweeps** (:func:`run_sweep`): a *point* is a dict of ``jaxtex drape`` options
(``{"sample": "A", "element": "10mm", "seed": 3, "dynamic": True}``; keys with ``-`` or
``_``, values as on the command line, ``True`` for a flag, a list for a repeated option;
any option ``jaxtex drape`` has, present or added later, passes through unchanged except
``--out``, which the sweep sets). Every point is validated before anything runs (one-line
:class:`~jaxtex.errors.JaxtexError` naming the point). Each runs in its own folder
``OUT/<name>`` through the in-process entry of the CLI (``jaxtex.cli.drape.run``) in a
worker process, whose stdout/stderr go to ``OUT/<name>/drape.log``. When a point is done
its record ``OUT/<name>/summary.json`` is written atomically (a temporary file renamed
over it): the drape's own summary plus ``"sweep": {"point", "argv", "status",
"exit_code", "error", "worker_seconds", "xla_flags", "worker_pid"}``. A rerun skips
every point whose record holds the same point (``retry_failed=True`` reruns the failed
ones, an interrupted one (Ctrl-C) always reruns); a failed
point (an exception in the drape, or a worker process that died) is recorded with its
status and a one-line error and does not stop the others. ``OUT/sweep.json`` lists every
point's folder and status.

**Thread-count independence**: each worker runs JAX, BLAS and the IPC Toolkit
single-threaded (:func:`single_threaded`, before the worker's JAX backend starts), so a
point's
result does not depend on how many workers run beside it or on the machine's cores.

**Engines**: a local process pool (``workers`` processes, ``spawn`` start method; the
default), or an existing Dask distributed cluster given its scheduler address
(``scheduler="tcp://host:8786"``). Dask rather than Ray: dask and distributed are pure-
Python wheels (Ray's is ~70 MB of compiled code and starts its own server processes),
and ``distributed.LocalCluster`` gives the tests a real two-process cluster. Dask workers
must be able to import jaxtex and see ``OUT`` (a shared file system); start them
single-threaded with the environment of :data:`SINGLE_THREAD_ENV`, e.g.
``XLA_FLAGS="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
OMP_NUM_THREADS=1 dask worker tcp://host:8786 --nthreads 1 --nworkers 4`` (a worker that
has not started JAX yet gets the environment from its first task anyway).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import hashlib
import itertools
import json
import os
import re
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

# Nothing here starts JAX's backend at import (jaxtex.parallel imports JAX and sets its
# config only): a worker process sets its threading environment (SINGLE_THREAD_ENV) first.
from jaxtex.parallel import SINGLE_THREAD_ENV, single_threaded  # noqa: F401  (re-exported)

#: summary keys that are wall-clock times (differ between identical runs)
TIMING_KEYS = ("seconds", "compile_seconds", "solve_seconds", "worker_seconds")
#: drape options the sweep sets itself
RESERVED = ("out",)
RECORD = "summary.json"


def _error(message: str):
    from jaxtex.errors import JaxtexError

    return JaxtexError(message)


# ============================================================ homogenisation sweeps

_LEAF = re.compile(r"^fabric((?:\.[A-Za-z_][A-Za-z0-9_]*)+)$")


def fabric_getter(name: str, fabric) -> Callable:
    """``f(spec) -> leaf`` for a dotted input name ``fabric.<FabricSpec float leaf>``
    (e.g. ``fabric.friction``, ``fabric.warp.density_per_m``); JaxtexError naming it
    unless it is one."""
    import jax.numpy as jnp

    m = _LEAF.match(str(name))
    if not m:
        raise _error(f"sweep input {name!r} is not a fabric input like fabric.friction or "
                     "fabric.warp.density_per_m")
    from jaxtex.gradcheck import leaf_getter

    get = leaf_getter(m.group(1)[1:].split("."))
    try:
        v = get(fabric)
    except AttributeError:
        raise _error(f"sweep input {name!r} names no FabricSpec field (e.g. fabric.friction, "
                     "fabric.warp.density_per_m, fabric.weft.semi_width_m)") from None
    if not (hasattr(v, "dtype") and jnp.issubdtype(v.dtype, jnp.inexact) and v.ndim == 0):
        raise _error(f"sweep input {name!r} is not a continuous scalar parameter")
    return get


def _with_values(fabric, getters: Sequence[Callable], values):
    """``fabric`` with leaf ``getters[j]`` set to ``values[j]`` (traceable)."""
    import equinox as eqx

    return eqx.tree_at(lambda f: tuple(g(f) for g in getters), fabric,
                       tuple(values[j] for j in range(len(getters))))


def homogenize_sweep(fabric, inputs: Mapping[str, Sequence[float]], *,
                     devices: Sequence | None = None) -> dict:
    """Homogenise ``fabric`` at every point of ``inputs`` in one sharded ``vmap`` batch.

    ``inputs``: dotted input name -> values (N,) in SI units, all of one length N (build a
    grid with :func:`grid`). ``devices``: the JAX devices of the 1-D mesh (default all of
    ``jax.devices()``); the batch is padded (repeating its last point) to a multiple of
    their number and sharded along it. Returns ``{"inputs": {name: (N,)}, "A": (N, 2, 2, 2,
    2) N/m, "B": (N, ...) N, "D": (N, ...) N*m, "devices": count}`` as numpy arrays. Every
    point is validated on the host first (JaxtexError naming the point and the field).
    """
    import jax
    import jax.numpy as jnp
    import numpy as np
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    from jaxtex.fabric.spec import validate_fabric
    from jaxtex.unitcell.homogenize import homogenize

    names = list(inputs)
    if not names:
        raise _error("homogenize_sweep needs at least one input (e.g. fabric.friction)")
    getters = [fabric_getter(n, fabric) for n in names]
    cols = []
    for n in names:
        try:
            col = np.asarray(inputs[n], dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise _error(f"sweep input {n!r} must be a list of numbers") from None
        cols.append(col)
    count = len(cols[0])
    if count == 0 or any(len(c) != count for c in cols):
        raise _error("sweep inputs must be non-empty and of one length, got "
                     + ", ".join(f"{n}: {len(c)}" for n, c in zip(names, cols, strict=True)))
    values = np.stack(cols, axis=1)                                       # (N, k)
    for i, row in enumerate(values):
        try:
            validate_fabric(_with_values(fabric, getters, row))
        except Exception as exc:
            shown = ", ".join(f"{n}={v:g}" for n, v in zip(names, row, strict=True))
            raise _error(f"sweep point {i} ({shown}): {exc}") from None
    devs = list(devices) if devices is not None else jax.devices()
    pad = (-count) % len(devs)
    padded = np.concatenate([values, np.repeat(values[-1:], pad, axis=0)], axis=0)
    sharding = NamedSharding(Mesh(np.asarray(devs), ("batch",)), PartitionSpec("batch"))

    def one(row):
        h = homogenize(_with_values(fabric, getters, row))
        return h.A, h.B, h.D

    # one shard per device, dispatched to each device's queue (they run concurrently)
    # and assembled into global arrays with the batch sharding: the same layout as
    # jit(..., out_shardings=sharding) on the sharded batch, whose partitioned program
    # wedged on 2 forced host devices for the twill cells (every XLA thread idle, 4 of 4
    # runs; jax 0.10.1), while these single-device programs ran every time
    kernel = jax.jit(jax.vmap(one))
    shards = [kernel(jax.device_put(jnp.asarray(chunk), d))
              for chunk, d in zip(np.split(padded, len(devs)), devs, strict=True)]
    A, B, D = (jax.make_array_from_single_device_arrays(
        (len(padded),) + shards[0][k].shape[1:], sharding, [sh[k] for sh in shards])
        for k in range(3))
    return {"inputs": {n: c for n, c in zip(names, cols, strict=True)},
            "A": np.asarray(A)[:count], "B": np.asarray(B)[:count],
            "D": np.asarray(D)[:count], "devices": len(devs)}


def grid(axes: Mapping[str, Sequence[Any]]) -> list[dict]:
    """The cartesian product of ``axes`` (name -> values) as a list of point dicts, the
    last name varying fastest."""
    names = list(axes)
    for n in names:
        v = axes[n]
        if isinstance(v, (str, bytes)) or not isinstance(v, Sequence) or not len(v):
            raise _error(f"grid axis {n!r} must be a non-empty list of values, got {v!r}")
    return [dict(zip(names, combo, strict=True))
            for combo in itertools.product(*(axes[n] for n in names))]


# ============================================================ drape points


def canonical(point: Mapping[str, Any]) -> dict:
    """``point`` as its JSON round trip with ``_`` keys spelt with ``-`` (the form
    records hold and compare)."""
    return json.loads(json.dumps({str(k).replace("_", "-"): v for k, v in point.items()}))


def point_digest(point: Mapping[str, Any]) -> str:
    """10 hex digits of the SHA-1 of the canonical point (sorted keys)."""
    text = json.dumps(canonical(point), sort_keys=True, separators=(",", ":"))
    return hashlib.sha1(text.encode()).hexdigest()[:10]


def drape_argv(point: Mapping[str, Any], label: str = "point") -> list[str]:
    """The ``jaxtex drape`` arguments of a point dict (module docstring); JaxtexError
    naming ``label`` and the option unless every value is a string, number or flag."""
    if not isinstance(point, Mapping):
        raise _error(f"{label} must be a table of jaxtex drape options, got "
                     f"{type(point).__name__} {point!r}")
    argv: list[str] = []
    for key, value in point.items():
        opt = str(key).replace("_", "-")
        if not re.fullmatch(r"[a-z][a-z0-9-]*", opt):
            raise _error(f"{label}: {key!r} is not a jaxtex drape option name")
        if opt in RESERVED:
            raise _error(f"{label}: --{opt} is set by the sweep (each point gets its own "
                         "folder)")
        for v in value if isinstance(value, list) else [value]:
            if v is True:
                argv.append(f"--{opt}")
            elif v is False or v is None:
                continue
            elif isinstance(v, (str, int, float)):
                argv += [f"--{opt}", str(v)]
            else:
                raise _error(f"{label}: --{opt} must be a string, number or true/false, "
                             f"got {v!r}")
    return argv


def options_from_argv(argv: Sequence[str]) -> dict:
    """The point dict of command-line drape options (inverse of :func:`drape_argv`):
    ``--name value`` or ``--name=value``, a bare ``--flag`` is True, a repeated option a
    list."""
    out: dict[str, Any] = {}
    items = list(argv)
    i = 0
    while i < len(items):
        tok = items[i]
        if not tok.startswith("--") or len(tok) < 3:
            raise _error(f"drape options: expected --NAME [VALUE], got {tok!r}")
        name, eq, value = tok[2:].partition("=")
        if eq:
            val: Any = value
        elif i + 1 < len(items) and not items[i + 1].startswith("--"):
            val = items[i + 1]
            i += 1
        else:
            val = True
        if name in out:
            prev = out[name]
            out[name] = (prev if isinstance(prev, list) else [prev]) + [val]
        else:
            out[name] = val
        i += 1
    return out


def _drape_parser():
    """The ``jaxtex drape`` parser, its argparse errors raised as JaxtexError."""
    import argparse

    from jaxtex.cli.drape import register

    def error(message):
        raise _error(message)

    top = argparse.ArgumentParser(prog="jaxtex", add_help=False)
    sub = top.add_subparsers(dest="command")
    register(sub)
    for p in (top, sub.choices["drape"]):
        p.error = error  # type: ignore[method-assign]
    return top


def check_point(argv: Sequence[str], label: str = "point"):
    """Parse and validate one drape point's arguments like ``jaxtex drape`` does before
    it solves (options, lengths, numbers; not yet the fabric and mesh, which a run
    checks); returns the argparse namespace; JaxtexError ``"<label>: <message>"``."""
    from jaxtex.cli.drape import scene_inputs

    try:
        args = _drape_parser().parse_args(["drape", *argv, "--out", os.devnull])
        scene_inputs(args)
    except SystemExit:  # --help or a parser that exits on its own
        raise _error(f"{label}: not a valid set of jaxtex drape options: "
                     f"{' '.join(argv)}") from None
    except Exception as exc:
        from jaxtex.errors import JaxtexError

        if not isinstance(exc, JaxtexError):
            raise
        raise _error(f"{label}: {exc}") from None
    return args


# ============================================================ the worker


def write_json_atomic(path: Path, obj: Any) -> None:
    """Write ``obj`` as JSON to ``path`` through a temporary file renamed over it."""
    from jaxtex.cli._common import jsonable

    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(jsonable(obj), fh, indent=1)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def run_point(argv: Sequence[str], folder: str, post: Callable | None = None) -> dict:
    """Run one drape (``jaxtex drape ARGV --out FOLDER --quiet --step-lines``) in this
    process with its output (a line per load step) in ``FOLDER/drape.log``; never raises
    for a failed drape. Returns ``{"status", "exit_code", "error", "worker_seconds",
    "xla_flags", "summary"}`` (the drape's summary.json, or None); ``post(folder, args)``
    (a module-level function) may add a ``"post"`` dict of derived results."""
    flags = single_threaded()
    from jaxtex.errors import JaxtexError

    t0 = time.perf_counter()
    os.makedirs(folder, exist_ok=True)
    out = {"status": "error", "exit_code": None, "error": None, "summary": None,
           "xla_flags": flags["XLA_FLAGS"], "pid": os.getpid()}
    with open(os.path.join(folder, "drape.log"), "w") as log, \
            contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
        try:
            from jaxtex.cli import build_parser

            args = build_parser().parse_args(["drape", *argv, "--out", folder, "--quiet",
                                             "--step-lines"])
            rc = int(args.func(args) or 0)
            out["exit_code"] = rc
            with open(os.path.join(folder, RECORD)) as fh:
                out["summary"] = json.load(fh)
            out["status"] = out["summary"].get("status", "completed" if rc == 0 else "failed")
            if post is not None and out["status"] == "completed":
                try:
                    out["post"] = post(folder, args)
                except Exception:
                    out["status"] = "error"  # the drape is kept; a retry recomputes both
                    raise
        except SystemExit as exc:
            out["error"] = f"jaxtex drape exited with status {exc.code}"
        except Exception as exc:  # recorded; the traceback goes to drape.log
            traceback.print_exc()
            msg = str(exc).strip().splitlines()
            first = msg[0] if msg else ""
            out["error"] = first if isinstance(exc, JaxtexError) else \
                f"{type(exc).__name__}: {first}"
    out["worker_seconds"] = time.perf_counter() - t0
    return out


# ============================================================ engines


def _local_engine(tasks: list[tuple], workers: int) -> Iterator[tuple[int, dict]]:
    """(index, result) of ``run_point(*task)`` as they finish, in a spawn process pool.
    Points in flight when a worker process dies are rerun one per fresh process, so only
    the point that kills its process is recorded as failed."""
    import multiprocessing as mp
    from concurrent.futures.process import BrokenProcessPool

    ctx = mp.get_context("spawn")
    lost: list[int] = []
    with cf.ProcessPoolExecutor(max_workers=max(1, min(workers, len(tasks))), mp_context=ctx,
                                initializer=single_threaded) as pool:
        futs = {pool.submit(run_point, *t): i for i, t in enumerate(tasks)}
        for fut in cf.as_completed(futs):
            try:
                yield futs[fut], fut.result()
            except BrokenProcessPool:
                lost.append(futs[fut])
    for i in sorted(lost):
        with cf.ProcessPoolExecutor(max_workers=1, mp_context=ctx,
                                    initializer=single_threaded) as pool:
            try:
                yield i, pool.submit(run_point, *tasks[i]).result()
            except BrokenProcessPool as exc:
                yield i, {"status": "error", "error": f"worker process died ({exc})",
                          "exit_code": None, "summary": None}


def dask_client(scheduler: str):
    """A ``distributed.Client`` connected to the scheduler at ``scheduler``; JaxtexError
    in one line if Dask is not installed or nothing answers within 10 s."""
    try:
        from distributed import Client
    except ImportError:
        raise _error("--scheduler needs Dask distributed: pip install 'jaxtex[distributed]'"
                     ) from None
    try:
        return Client(scheduler, timeout="10s")
    except (OSError, TimeoutError, ValueError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else ""
        raise _error(f"--scheduler {scheduler!r}: cannot connect to a Dask scheduler "
                     f"({type(exc).__name__}: {first})") from None


def _dask_engine(tasks: list[tuple], client) -> Iterator[tuple[int, dict]]:
    """(index, result) of ``run_point(*task)`` on a Dask cluster (``client``, closed
    at the end)."""
    from distributed import as_completed

    try:
        stamp = time.time_ns()
        futs = [client.submit(run_point, *t, pure=False, key=f"jaxtex-point-{i}-{stamp}")
                for i, t in enumerate(tasks)]
        index = {f.key: i for i, f in enumerate(futs)}
        for fut in as_completed(futs):
            try:
                res = fut.result()
            except Exception as exc:  # KilledWorker, a lost connection ...
                first = str(exc).splitlines()[0] if str(exc) else ""
                res = {"status": "error", "exit_code": None, "summary": None,
                       "error": f"{type(exc).__name__}: {first}"}
            yield index[fut.key], res
    finally:
        client.close()


# ============================================================ the sweep


@dataclass
class SweepResult:
    """What :func:`run_sweep` did: ``records`` (one per point, in order: the record
    written to its summary.json), ``folders`` (Path per point), ``ran`` / ``skipped``
    (indices of points run now / already done), ``failed`` (indices not completed)."""

    records: list[dict]
    folders: list[Path]
    ran: list[int] = field(default_factory=list)
    skipped: list[int] = field(default_factory=list)
    failed: list[int] = field(default_factory=list)


def read_record(folder: Path) -> dict | None:
    """The sweep record in ``folder`` (None if absent, unreadable or not a sweep's)."""
    try:
        with open(Path(folder) / RECORD) as fh:
            rec = json.load(fh)
    except (OSError, ValueError):
        return None
    return rec if isinstance(rec, dict) and isinstance(rec.get("sweep"), dict) else None


def run_sweep(points: Sequence[Mapping[str, Any]], out: str | Path, *, workers: int = 1,
              scheduler: str | None = None, names: Sequence[str] | None = None,
              retry_failed: bool = False, progress: bool = True,
              post: Callable | None = None) -> SweepResult:
    """Run the drape of every point (module docstring), resumably, into ``out``.

    ``points``: dicts of ``jaxtex drape`` options. ``workers``: local worker processes
    (ignored with ``scheduler``, a Dask scheduler address). ``names``: folder names per
    point (default ``pt_<digest>`` of the point, stable when points are added or
    reordered). ``post(folder, args)``: a module-level function run in the worker after
    a completed drape; its dict goes to the record's ``"post"``. Raises JaxtexError
    (nothing run) for a bad point, duplicate points or names, or ``workers < 1``.
    """
    if isinstance(points, Mapping) or not isinstance(points, Sequence) or not len(points):
        raise _error("a sweep needs a non-empty list of points (tables of jaxtex drape "
                     "options)")
    if not isinstance(workers, int) or workers < 1:
        raise _error(f"--workers must be an integer >= 1, got {workers!r}")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise _error(f"--out {str(out)!r} is a file, expected a folder")
    argvs = [drape_argv(p, f"point {i}") for i, p in enumerate(points)]
    for i, a in enumerate(argvs):
        check_point(a, f"point {i} ({' '.join(a)})")
    if names is None:
        names = [f"pt_{point_digest(p)}" for p in points]
    names = [str(n) for n in names]
    if len(names) != len(points):
        raise _error(f"{len(names)} names for {len(points)} points")
    seen: dict[str, int] = {}
    for i, n in enumerate(names):
        if n in seen:
            raise _error(f"point {i} duplicates point {seen[n]} (folder {n!r})")
        seen[n] = i
    out.mkdir(parents=True, exist_ok=True)
    folders = [out / n for n in names]
    canon = [canonical(p) for p in points]
    records: list[dict | None] = [None] * len(points)
    res = SweepResult(records=[], folders=folders)
    todo = []
    for i, f in enumerate(folders):
        rec = read_record(f)
        status = rec["sweep"].get("status") if rec else None
        if rec is not None and rec["sweep"].get("point") == canon[i] and (
                status == "completed" or (status != "interrupted" and not retry_failed)):
            records[i] = rec
            res.skipped.append(i)
        else:
            todo.append(i)
    tasks = [(argvs[i], str(folders[i]), post) for i in todo]
    from tqdm.auto import tqdm

    client = dask_client(scheduler) if scheduler and tasks else None
    bar = tqdm(total=len(points), initial=len(res.skipped), desc="sweep", unit="drape",
               disable=not progress, file=sys.stderr)
    try:
        if tasks:
            engine = (_dask_engine(tasks, client) if client is not None
                      else _local_engine(tasks, workers))
            for k, r in engine:
                i = todo[k]
                records[i] = _record(r, canon[i], argvs[i])
                write_json_atomic(folders[i] / RECORD, records[i])
                res.ran.append(i)
                bar.set_postfix(failed=sum(1 for x in records if x and _failed(x)),
                                refresh=False)
                bar.update(1)
    finally:
        bar.close()
        _write_index(out, folders, records, canon)
    res.records = records  # type: ignore[assignment]
    res.failed = [i for i, r in enumerate(records) if r is None or _failed(r)]
    return res


def _failed(rec: dict) -> bool:
    return rec["sweep"].get("status") != "completed"


def _record(result: dict, point: dict, argv: list[str]) -> dict:
    """The summary.json of a finished point: the drape's summary + the ``sweep`` entry."""
    rec = dict(result.get("summary") or {"status": result.get("status", "error")})
    rec["sweep"] = {"point": point, "argv": argv, "status": result.get("status", "error"),
                    "exit_code": result.get("exit_code"), "error": result.get("error"),
                    "worker_seconds": result.get("worker_seconds"),
                    "xla_flags": result.get("xla_flags"), "worker_pid": result.get("pid")}
    if "post" in result:
        rec["post"] = result["post"]
    return rec


def _write_index(out: Path, folders, records, canon) -> None:
    rows = [{"folder": f.name, "point": c,
             "status": r["sweep"]["status"] if r else "not run",
             "error": r["sweep"].get("error") if r else None}
            for f, r, c in zip(folders, records, canon, strict=True)]
    write_json_atomic(out / "sweep.json", {"points": rows})


def strip_timings(obj: Any) -> Any:
    """``obj`` without its wall-clock entries (:data:`TIMING_KEYS`, at any depth), the
    part of a record two identical runs share bit for bit."""
    if isinstance(obj, dict):
        return {k: strip_timings(v) for k, v in obj.items() if k not in TIMING_KEYS
                and k not in ("pid", "worker_pid")}
    if isinstance(obj, list):
        return [strip_timings(v) for v in obj]
    return obj


# ============================================================ spec files


def load_spec(path: str | Path) -> list[dict]:
    """The points of a sweep spec file (TOML or JSON by suffix): ``base`` (options of
    every point), ``grid`` (option -> list of values: their cartesian product) and/or
    ``points`` (a list of option tables); grid points first, each merged over ``base``.
    JaxtexError naming the file and the problem."""
    p = Path(path)
    if not p.is_file():
        raise _error(f"sweep spec {str(path)!r} not found")
    try:
        if p.suffix.lower() == ".json":
            data = json.loads(p.read_text())
        else:
            try:
                import tomllib
            except ModuleNotFoundError:  # Python 3.10
                import tomli as tomllib  # type: ignore[no-redef]
            data = tomllib.loads(p.read_text())
    except (ValueError, OSError) as exc:
        raise _error(f"sweep spec {str(path)!r} is not valid "
                     f"{'JSON' if p.suffix.lower() == '.json' else 'TOML'}: "
                     f"{str(exc).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise _error(f"sweep spec {str(path)!r}: expected a table with base, grid, points")
    unknown = [k for k in data if k not in ("base", "grid", "points")]
    if unknown:
        raise _error(f"sweep spec {str(path)!r}: unknown key {unknown[0]!r} (expected base, "
                     "grid, points)")
    base = data.get("base", {})
    g = data.get("grid", {})
    listed = data.get("points", [])
    if not isinstance(base, dict) or not isinstance(g, dict):
        raise _error(f"sweep spec {str(path)!r}: base and grid must be tables")
    if not isinstance(listed, list) or not all(isinstance(x, dict) for x in listed):
        raise _error(f"sweep spec {str(path)!r}: points must be a list of tables")
    try:
        pts = (grid(g) if g else []) + list(listed)
    except Exception as exc:
        raise _error(f"sweep spec {str(path)!r}: {exc}") from None
    if not pts:
        raise _error(f"sweep spec {str(path)!r} defines no point (give grid or points)")
    return [{**base, **pt} for pt in pts]
