"""Benchmark: memory mappings held by compiled executables, and the persistent cache's
load time on this CPU (where JAX 0.10.1 logs a false "machine type" error per load).

1. Compiles 300 small distinct jitted functions in this process and counts
   ``/proc/self/maps`` before, after, and after :func:`jaxtex.release_compiled`.
2. Compiles one larger function (300 chained elementwise ops and its gradient) in a fresh
   process, three times with a fresh cache directory (cold) and three times from a
   filled one (load), and counts the XLA "AOT result" error lines a load prints with
   ``TF_CPP_MIN_LOG_LEVEL=1`` (jax's own default) and with jaxtex's default.

Writes benchmarks/results/memory_maps.json and prints a table.

    python benchmarks/bench_memory_maps.py
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

CHILD = """
import time, sys
import jaxtex, jax, jax.numpy as jnp
def f(x):
    for i in range(300):
        x = jnp.sin(x) * (1 + i * 1e-3) + jnp.cos(x[::-1])
    return x.sum()
t = time.perf_counter(); jax.jit(jax.grad(f)).lower(jnp.ones(1000)).compile()
print(time.perf_counter() - t)
"""


def child(cache: str, log_level: str | None) -> tuple[float, int]:
    env = {k: v for k, v in os.environ.items() if k != "TF_CPP_MIN_LOG_LEVEL"}
    env.update(JAXTEX_CACHE_DIR=cache, JAX_PLATFORMS="cpu")
    if log_level is not None:
        env["TF_CPP_MIN_LOG_LEVEL"] = log_level
    r = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True,
                       text=True, timeout=300, check=True)
    return float(r.stdout.strip().splitlines()[-1]), r.stderr.count("AOT result")


def main():
    import jax
    import jax.numpy as jnp

    import jaxtex

    n0 = jaxtex.memory_maps()
    fs = [jax.jit(lambda x, i=i: jnp.sin(x) * i + jnp.cos(x) ** 2) for i in range(300)]
    for f in fs:
        f(jnp.ones(10)).block_until_ready()
    n1 = jaxtex.memory_maps()
    del fs, f
    jaxtex.release_compiled()
    n2 = jaxtex.memory_maps()
    cold, load = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(3):
            cold.append(child(os.path.join(tmp, f"cold{i}"), None)[0])
        filled = os.path.join(tmp, "filled")
        child(filled, None)
        for _ in range(3):
            load.append(child(filled, None)[0])
        errors_jax_default = child(filled, "1")[1]
        errors_jaxtex_default = child(filled, None)[1]
    out = {"functions": 300, "maps_before": n0, "maps_after_compiling": n1,
           "maps_after_release": n2, "maps_per_executable": (n1 - n0) / 300,
           "vm_max_map_count": int(open("/proc/sys/vm/max_map_count").read()),
           "compile_cold_s": cold, "compile_from_cache_s": load,
           "aot_error_lines_per_load": {"TF_CPP_MIN_LOG_LEVEL=1 (jax's default)":
                                        errors_jax_default,
                                        "jaxtex's default (3)": errors_jaxtex_default},
           "cpu_count": os.cpu_count()}
    path = os.path.join(ROOT, "benchmarks", "results", "memory_maps.json")
    with open(path, "w") as fh:
        json.dump(out, fh, indent=1)
    print(f"maps: {n0} -> {n1} after 300 executables -> {n2} after release_compiled "
          f"({out['maps_per_executable']:.1f} per executable; limit "
          f"{out['vm_max_map_count']})")
    print(f"compile cold {', '.join(f'{c:.2f}' for c in cold)} s; from the cache "
          f"{', '.join(f'{c:.2f}' for c in load)} s")
    print(f"XLA 'AOT result' error lines per load: {errors_jax_default} at jax's log "
          f"level, {errors_jaxtex_default} at jaxtex's")


if __name__ == "__main__":
    main()
