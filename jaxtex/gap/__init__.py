"""Sim-to-real gap diagnosis (spec/measurement-case.md): where simulation and measurement
differ, which effect of :mod:`jaxtex.effects` explains it, how far the gap shrinks.

Shear-frame curves: :mod:`jaxtex.gap.measure` (resampling, noise), :mod:`jaxtex.gap.shear`
(spread, fits, evidence, diagnosis), :mod:`jaxtex.gap.case` (a case folder to a report).
"""

from jaxtex.gap.measure import ShearData, shear_data_from_angles, shear_data_from_curve
from jaxtex.gap.shear import ShearDiagnosis, diagnose_shear, predict

__all__ = ["ShearData", "ShearDiagnosis", "diagnose_shear", "predict",
           "shear_data_from_angles", "shear_data_from_curve"]
