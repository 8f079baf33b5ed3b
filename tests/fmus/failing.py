"""Test FMU: an integrator whose doStep raises once t >= fail_at (default 1 s)."""
from integrator import integrator


class failing(integrator):  # noqa: N801 (the class name is the FMI model identifier)
    FAIL_AT = 1.0
