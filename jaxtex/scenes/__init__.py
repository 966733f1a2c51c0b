"""Scenes: the experiments, each a differentiable description of what is solved.

* :mod:`jaxtex.scenes.process` -- :class:`Process`, the forming process of a drape;
* :mod:`jaxtex.scenes.drape` -- :class:`DrapeScene` (punch and die, sphere), its host
  solve and trajectory adjoint;
* :mod:`jaxtex.scenes.differentiable` -- :func:`drape_states`, the drape as a
  ``jax.custom_vjp`` function of the scene;
* :mod:`jaxtex.scenes.frame_scene` -- the picture-frame scene (fast homogeneous path).
"""

from jaxtex.scenes.differentiable import drape_states, last_result
from jaxtex.scenes.drape import (
    DrapeOptions,
    DrapeResult,
    DrapeScene,
    SolverConstants,
    drape,
    drape_scene,
    scene_params,
    scene_x0,
    solve_drape,
)
from jaxtex.scenes.frame_scene import ShearFrameScene, frame_force, shear_frame_scene
from jaxtex.scenes.process import Process

__all__ = ["DrapeOptions", "DrapeResult", "DrapeScene", "Process", "ShearFrameScene",
           "SolverConstants", "drape", "drape_scene", "drape_states", "frame_force",
           "last_result", "scene_params", "scene_x0", "shear_frame_scene", "solve_drape"]
