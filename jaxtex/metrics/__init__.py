"""Wrinkle metrics of formed sheets: the smooth ones (fold measure, fold bending energy,
the phase-free fold spectrum by ring), the counted ones (fold count, amplitudes, each
fold's azimuth, wavelength and orientation, ring profiles) and the self-intersection
check of folds."""

from jaxtex.metrics.intersections import self_intersections
from jaxtex.metrics.spectrum import azimuthal_spectrum, fold_spectrum
from jaxtex.metrics.wrinkles import (
    fold_bending_energy,
    fold_list,
    fold_measure,
    region_radii,
    ring_profile,
    ring_profile_smooth,
    surface_deviation,
    wrinkle_metrics,
)

__all__ = ["azimuthal_spectrum", "fold_bending_energy", "fold_list", "fold_measure",
           "fold_spectrum", "region_radii", "ring_profile", "ring_profile_smooth",
           "self_intersections", "surface_deviation", "wrinkle_metrics"]
