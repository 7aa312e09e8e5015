"""bearing_model: the Variable Friction System (VFS) bearing element and its tools.

SI units throughout (m, N, s, kg). Horizontal forces are the bearing's resisting force, positive
for positive displacement in steady sliding; the vertical load W is positive in compression.
"""

from . import about
from .about import __version__ as __version__
from .bearing import UniaxialVFS, VFSBearing
from .element import Params, Response, State, trial
from .errors import (
    BearingSpecError,
    ConvergenceError,
    GeometryError,
    InputError,
    KernelUnavailable,
    VFSError,
)
from .friction import (
    FRICTION_LAWS,
    Coulomb,
    LawBase,
    LawParameter,
    Mokha,
    VelDependent,
    make_friction,
    register_law,
)
from .simulate import simulate
from .spec import BearingSpec, Ring, list_presets, load_bearing, save_bearing

about.warn_if_reference_path()

__all__ = [
    "BearingSpec",
    "BearingSpecError",
    "ConvergenceError",
    "Coulomb",
    "FRICTION_LAWS",
    "GeometryError",
    "InputError",
    "KernelUnavailable",
    "LawBase",
    "LawParameter",
    "Mokha",
    "Params",
    "Response",
    "Ring",
    "State",
    "UniaxialVFS",
    "VFSBearing",
    "VFSError",
    "VelDependent",
    "list_presets",
    "load_bearing",
    "make_friction",
    "register_law",
    "save_bearing",
    "simulate",
    "trial",
]
