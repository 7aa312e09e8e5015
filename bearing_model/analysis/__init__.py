"""Time-history analysis of base-isolated structures on VFS bearings.

- :mod:`.run`: :func:`run_analysis` / :func:`rigid_mass`, :class:`AnalysisResult` and the EDPs,
  :func:`make_element` (which element a bearing description runs on);
- :mod:`.integrator`: Newmark constants, the sub-stepping driver, convergence rules, energy
  bookkeeping shared by the loops;
- :mod:`.rigid`: the rigid-mass loop (x, x-y, or with the vertical dof);
- :mod:`.stick`: stick models, and the generic reference path of the rigid mass;
- :mod:`.compiled`: the compiled driver (``kernel/vfs_analysis*.c``, the same loops around the
  element's ``vfs_trial``), which :func:`run_analysis` uses for VFS elements; the Python loops
  above are the reference it is tested against; ``compiled.run_batch`` runs many analyses in
  one call;
- :mod:`.structure`, :mod:`.groundmotion`, :mod:`.spectra`: the inputs and the response spectra;
- :mod:`.opensees`: cross-checks on OpenSees (openseespy, a test dependency).

Units: SI (m, s, kg, N). Forces on the bearing are its resisting force; W is positive in
compression.
"""

from ..multilinear import MultilinearBearing
from ..units import G
from .groundmotion import GroundMotion
from .integrator import BETA, GAMMA
from .opensees import opensees_rigid_mass
from .run import AnalysisResult, make_element, rigid_mass, run_analysis
from .structure import Structure

__all__ = [
    "AnalysisResult",
    "BETA",
    "G",
    "GAMMA",
    "GroundMotion",
    "MultilinearBearing",
    "Structure",
    "make_element",
    "opensees_rigid_mass",
    "rigid_mass",
    "run_analysis",
]
