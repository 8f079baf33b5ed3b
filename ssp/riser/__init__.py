"""The riser application on top of the engine: the riser system and its parameter
sets and scenarios, the FMU builds, the metrics and report of a run, comparisons of
controller variants and parameter sweeps, and the libcosim cross-check.

This is the only part of ``ssp`` that knows the riser's component and variable names
(:mod:`ssp.riser.signals`) and the project's FMU builder (``fmus``).
"""
from pathlib import Path

HERE = Path(__file__).resolve().parent
DEFAULT_SSD = HERE / "riser.ssd"
PARAMETER_SETS = ("paper.ssv", "paper_no_current.ssv", "faults_midrun.ssv")
SCENARIOS = HERE / "scenarios"


def shipped_scenarios() -> dict[str, Path]:
    """The example scenarios in ssp/riser/scenarios/: name -> path."""
    return {p.stem: p for p in sorted(SCENARIOS.glob("*.json"))}
