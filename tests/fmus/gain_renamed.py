"""Test FMU: a gain whose output is called ``z`` (a variant that lacks ``y``)."""
from gain import gain


class gain_renamed(gain):  # noqa: N801 (the class name is the FMI model identifier)
    OUTPUT = "z"
