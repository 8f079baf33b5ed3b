"""Test FMU: an integrator whose doStep raises once t >= fail_at (default 1 s)."""
from integrator import integrator


class failing(integrator):
    FAIL_AT = 1.0
