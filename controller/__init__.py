"""Controller cores (pure numpy): fuzzy basis, backlash inverses, AFFTC and baselines.

Every variant follows :class:`Controller`; build one with :func:`make_controller`. The FMU
slave registers parameters from :data:`PARAMETER_TABLE` and monitors from
:data:`MONITOR_NAMES`. Equations and choices: controller/README.md.
"""
from .afftc import AfftcController, AfftcGains
from .backlash_inverse import NoInverse, NonsmoothInverse, SmoothInverse, g_left, g_right
from .fuzzy import fuzzy_basis, fuzzy_inputs
from .interface import (COMMAND_NAMES, MEASUREMENT_NAMES, MONITOR_NAMES, MONITOR_TABLE,
                        MONITOR_UNITS, Controller)
from .parameters import DEFAULTS, DIRECTIONS, PARAMETER_TABLE, ParameterError, resolve
from .pd import PdController, ZeroController, pd_gains
from .variants import VARIANTS, make_controller

__all__ = [
    "AfftcController", "AfftcGains", "COMMAND_NAMES", "Controller", "DEFAULTS", "DIRECTIONS",
    "MEASUREMENT_NAMES", "MONITOR_NAMES", "MONITOR_TABLE", "MONITOR_UNITS", "NoInverse",
    "NonsmoothInverse", "PARAMETER_TABLE", "ParameterError", "PdController", "SmoothInverse",
    "VARIANTS", "ZeroController", "fuzzy_basis", "fuzzy_inputs", "g_left", "g_right",
    "make_controller", "pd_gains", "resolve",
]
