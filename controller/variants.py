"""make_controller: one constructor for every variant, from FMI-style parameters."""
from __future__ import annotations

from typing import Mapping

from .afftc import AfftcController, AfftcGains
from .interface import Controller
from .parameters import ParameterError, per_direction, resolve
from .pd import PdController, ZeroController

#: variant name -> backlash inverse of the AFFTC law (None: not an AFFTC variant).
VARIANTS: dict[str, str | None] = {
    "afftc": "smooth",
    "afftc_nonsmooth": "nonsmooth",
    "afftc_no_inverse": "none",
    "pd": None,
    "none": None,
}


def make_controller(variant: str, params: Mapping[str, float] | None = None) -> Controller:
    """A fresh controller of the named variant; ``params`` override PARAMETER_TABLE defaults.

    Raises ParameterError for an unknown variant, unknown parameter name or bad value.
    """
    if variant not in VARIANTS:
        raise ParameterError("variant", variant, f"must be one of {', '.join(VARIANTS)}")
    v = resolve(params)
    differentiate = bool(v["differentiate"])
    if variant == "pd":
        return PdController(per_direction(v, "Kp"), per_direction(v, "Kd"),
                            v["c_pi"], v["riser_length"], differentiate)
    if variant == "none":
        return ZeroController(v["c_pi"], v["riser_length"], differentiate)
    return AfftcController(AfftcGains.from_values(v), VARIANTS[variant],
                           kernel=bool(v["kernel"]))
