"""Test FMU: a gain whose output is called ``z`` (a variant that lacks ``y``)."""
from gain import gain


class gain_renamed(gain):
    OUTPUT = "z"
