"""Switchable physical effects (the model extensions of ``spec/measurement-case.md``)."""

from jaxtex.effects.base import Effect, apply_effects
from jaxtex.effects.shear_frame import SHEAR_FRAME_EFFECTS, ClampSlip, Compaction, Misalignment

__all__ = ["Effect", "apply_effects"]
__all__ += ["ClampSlip", "Compaction", "Misalignment", "SHEAR_FRAME_EFFECTS"]
from jaxtex.effects.drape import (  # noqa: E402
    DRAPE_EFFECTS,
    Anisotropy,
    CutRotation,
    Gravity,
    PlacementOffset,
    SelfContact,
    ToolFriction,
)

__all__ += ["Anisotropy", "CutRotation", "DRAPE_EFFECTS", "Gravity", "PlacementOffset",
            "SelfContact", "ToolFriction"]
EFFECTS = {**DRAPE_EFFECTS, **SHEAR_FRAME_EFFECTS}
__all__ += ["EFFECTS"]
