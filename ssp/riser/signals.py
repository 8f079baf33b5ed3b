"""The riser system's component and variable names, in one place.

The engine knows no names; the metrics, the report and the plots ask this module for
the columns they read (``component.variable``, as the recorder names them).
"""
from __future__ import annotations

import re
from dataclasses import dataclass

DIRECTIONS = ("d", "e", "f")


@dataclass(frozen=True)
class RiserSignals:
    """Where the riser's signals are: the names of the three components."""

    plant: str = "plant"
    actuator: str = "actuator"
    controller: str = "controller"

    def tip(self, j: str) -> str:
        return f"{self.plant}.tip_{j}"

    def force(self, j: str) -> str:
        return f"{self.actuator}.force_{j}"

    def actuator_command(self, j: str) -> str:
        """The command as the actuator received it (its connected input)."""
        return f"{self.actuator}.command_{j}"

    def command(self, j: str) -> str:
        """The command as the controller sent it (its output)."""
        return f"{self.controller}.command_{j}"

    @property
    def energy(self) -> str:
        return f"{self.plant}.energy"

    def stations(self, j: str, names) -> list[str]:
        """The profile columns ``plant.station_j[i]`` among ``names``, by station index."""
        pattern = re.compile(rf"^{re.escape(self.plant)}\.station_{j}\[(\d+)\]$")
        found = sorted((int(m.group(1)), n) for n in names if (m := pattern.match(n)))
        return [n for _, n in found]


RISER = RiserSignals()
