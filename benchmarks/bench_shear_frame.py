"""Shear-frame benchmark: one sheet simulation to 55 deg at the default mesh (sample B),
one calibration (Cao 2008 plain Twintex median, friction + jam modulus).

Targets: simulation <= 20 s, calibration <= 2 min. Prints a table and writes
benchmarks/results/shear_frame.json. Run: python benchmarks/bench_shear_frame.py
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


if __name__ == "__main__":
    main()
