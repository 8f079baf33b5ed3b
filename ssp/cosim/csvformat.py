"""The CSV lines of a block of floats, formatted in C (``csvformat.c``): each number as
``repr(float)`` writes it, byte for byte, at a few tens of nanoseconds a value where
``repr`` of the block as a nested list takes about 0.7 microseconds.

The C file is compiled once into the user cache by :mod:`ckernel`, the first time a
process writes a CSV; without a compiler (or with a library that does not load),
:func:`formatter` returns None and the reason, logs one note (logger
``ssp.cosim.csvformat``, once per process), and the writer keeps ``repr``
(:func:`ssp.cosim.observers.format_rows_repr`): the same bytes, slower.
"""
from __future__ import annotations

import ctypes
import functools
import logging
from pathlib import Path

import numpy as np

SOURCE = Path(__file__).with_name("csvformat.c")

logger = logging.getLogger(__name__)


class NativeFormatter:
    """The C formatter and its table of powers of ten (filled once, owned here)."""

    def __init__(self, lib: ctypes.CDLL):
        lib.csv_tables_size.restype = ctypes.c_size_t
        lib.csv_tables_size.argtypes = []
        lib.csv_tables_fill.restype = ctypes.c_int
        lib.csv_tables_fill.argtypes = [ctypes.c_void_p]
        lib.csv_block_bytes.restype = ctypes.c_size_t
        lib.csv_block_bytes.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
        lib.csv_format_block.restype = ctypes.c_size_t
        lib.csv_format_block.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_size_t,
                                         ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t]
        lib.csv_repr.restype = ctypes.c_int
        lib.csv_repr.argtypes = [ctypes.c_double, ctypes.c_void_p, ctypes.c_int,
                                 ctypes.c_char_p]
        self.lib = lib
        self.tables = ctypes.create_string_buffer(lib.csv_tables_size())
        lib.csv_tables_fill(self.tables)

    def rows(self, block: np.ndarray) -> bytes:
        """The CSV lines of the C-contiguous float64 ``block`` (rows x columns), as
        ASCII bytes: values separated by commas, each row ended by a newline."""
        rows, columns = block.shape
        if rows == 0 or columns == 0:
            return b"\n" * rows
        out = np.empty(self.lib.csv_block_bytes(rows, columns), dtype=np.uint8)
        written = self.lib.csv_format_block(block.ctypes.data, rows, columns, self.tables,
                                            out.ctypes.data, out.size)
        return out[:written].tobytes()

    def repr(self, value: float, exact: bool = False) -> str:
        """``repr(value)`` by the C code; ``exact``: every comparison with big integers
        (the path the 126-bit table makes unnecessary, kept for tests)."""
        out = ctypes.create_string_buffer(64)
        length = self.lib.csv_repr(value, self.tables, int(exact), out)
        return out.raw[:length].decode("ascii")


@functools.lru_cache(maxsize=None)
def formatter() -> tuple[NativeFormatter | None, str]:
    """(the C formatter, "") or (None, why not); looked for once per process, the note
    of a missing one logged once."""
    import ckernel  # here: a run that writes no CSV never pays for its imports

    lib, why = ckernel.load(SOURCE)
    if lib is None:
        logger.info("compiled CSV formatter unavailable (%s); writing floats with repr", why)
        return None, why
    return NativeFormatter(lib), ""
