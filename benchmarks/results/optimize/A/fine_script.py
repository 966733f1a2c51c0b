"""Record: the fine-mesh (5 mm) re-simulation of summary.json's baseline and optimum with
the same 4 members (the command's own fine stage hung; README, design optimisation).
Run from the repository root: python benchmarks/results/optimize/A/fine_script.py"""

import json
import sys
import time
from pathlib import Path

import numpy as np

from jaxtex.fabric import preset
from jaxtex.gradcheck import explicit_yarn_axes
from jaxtex.mold import punch_die
from jaxtex.scenes import Process
from optimize.robust import RobustObjective, draw_members, standard_error
from optimize.sweep import write_json_atomic

HERE = Path(__file__).parent
s = json.loads((HERE / "summary.json").read_text())
names = s["settings"]["vars"]
mold = punch_die(stroke=0.05)
proc = Process(cut_angle_deg=15.0, stroke_m=0.05)
fab = explicit_yarn_axes(preset("A"))
members = draw_members(s["ensemble"]["size"])
kw = dict(side_m=0.25, element_m=0.005, n_steps=5, physics="seed", imperfection_m=2e-4,
          quasi_static=True, self_contact_m=None)
u0, u1 = np.array(s["u_before"]), np.array(s["u_after"])
obj = RobustObjective(fab, proc, mold, names, members, kw, u0)
out = {"element_m": 0.005, "nodes": obj.n_nodes, "baseline_members_mm": [],
       "optimized_members_mm": []}
t0 = time.perf_counter()
for key, u in (("baseline_members_mm", u0), ("optimized_members_mm", u1)):
    for i in range(len(members)):
        out[key].append(1e3 * obj.value_member(u, i))
        out["seconds"] = time.perf_counter() - t0
        print(key, i, out[key][-1], out["seconds"], file=sys.stderr, flush=True)
        write_json_atomic(HERE / "fine.json", out)
b, o = np.array(out["baseline_members_mm"]), np.array(out["optimized_members_mm"])
out.update(baseline_fine=float(b.mean()), optimized_fine=float(o.mean()),
           spread_fine=standard_error(b), spread_fine_paired=standard_error(b - o),
           improvement_fine=float(1 - o.mean() / b.mean()))
write_json_atomic(HERE / "fine.json", out)
