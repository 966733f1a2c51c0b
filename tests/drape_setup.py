"""The small drape shared by the gradient and effect-contract tests: a 60 mm square
(10 mm grid, 85 nodes) on a ball rising 4 mm, under gravity, with tool friction 0.2,
placed 4.5 mm off the pole at a 15 deg cut (no symmetry makes a derivative vanish)."""

import jax.numpy as jnp

from jaxtex.mold import sphere
from jaxtex.scenes import Process

BAL = dict(a1111=8559.0, a2222=6000.0, a1212=311.2, a1122=14.2, d11=2e-4, d22=1.5e-4,
           areal_density=0.08)
MOLD = sphere(radius=0.1, stroke=0.004, below=True)
PROC = Process(cut_angle_deg=15.0, offset_m=(0.004, 0.002), gravity_m_per_s2=9.81,
               tool_friction=0.2, stroke_m=MOLD.stroke)
# a stiff fictitious inertia keeps the sliding modes well conditioned for differences
KW = dict(side_m=0.06, element_m=0.01, n_steps=2, imperfection_m=1e-4, seed=1,
          qs_inertia=1.0)
TIGHT = dict(KW, rtol=1e-9)


def draw_in(states):
    """Mean plan radius plus mean height of the final state (m)."""
    x = states[-1]
    return jnp.mean(jnp.sqrt(x[:, 0] ** 2 + x[:, 1] ** 2)) + jnp.mean(x[:, 2])
