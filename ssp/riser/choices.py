"""The riser application's choices that the command line offers in its parsers.

This module imports nothing, so that building the parsers (``--help``, argument errors)
imports none of the application's libraries.
"""

#: the y-range of the time-series figures (:func:`ssp.riser.plot.plot_results`): one
#: shared by every variant, each variant's own, or ``auto`` (:data:`SPREAD`)
Y_RANGES = ("auto", "shared", "per-variant")
SPREAD = 20.0  # auto: per-variant when the peaks differ by more than this factor
