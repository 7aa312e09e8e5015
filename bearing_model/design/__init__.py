"""Design tools for VFS bearings (issue 7): AVFS and FPS design by direct displacement-based
design, damping reduction factors, and the simplified method with the spectral-shape correction.

See docs/design.md for the equations, the corrections to the seed's typos and the table checks.
"""

from ..units import INCH, G
from ._core import (
    ACTIVATION_DISPLACEMENT,
    CoulombBearing,
    DesignError,
    backbone,
    loop_properties,
)
from .avfs import (
    AVFSDesign,
    alpha1_eq35,
    alpha2_fps,
    design_avfs,
    design_displacement_from_spectrum,
    zeta_eq33,
)
from .fps import FPSDesign, design_fps, fps_damping_pct
from .reduction import RULES, asce7_16_bm, reduction_factor, reduction_factors
from .simplified import simplified_method, simplified_method_batch
from .spectrum import DisplacementSpectrum, asce7_sa, asce7_spectrum, scf, shape_factor

__all__ = [
    "ACTIVATION_DISPLACEMENT", "G", "INCH", "CoulombBearing", "DesignError", "backbone",
    "loop_properties", "AVFSDesign", "alpha1_eq35", "alpha2_fps", "design_avfs",
    "design_displacement_from_spectrum", "zeta_eq33",
    "FPSDesign", "design_fps", "fps_damping_pct", "RULES", "asce7_16_bm", "reduction_factor",
    "reduction_factors", "simplified_method", "simplified_method_batch",
    "DisplacementSpectrum", "asce7_sa", "asce7_spectrum", "scf", "shape_factor",
]
