"""The C formatter of the CSV writer (ssp/cosim/csvformat.c): every number byte for byte
as repr(float) writes it, every text reading back to its double, the whole block as
format_rows_repr writes it, and the writer the same without the C library."""
import ctypes
import logging
import math
from fractions import Fraction

import numpy as np
import pytest

import ckernel
from ssp.cosim import csvformat
from ssp.cosim.observers import (CsvStream, format_rows, format_rows_bytes, format_rows_repr,
                                 header_line, read_csv, write_csv)

K_RANGE = range(-324, 293)      # the decimal exponents of the table
Q_RANGE = range(-1074, 972)     # the binary exponents of c 2^q


@pytest.fixture(scope="module")
def native():
    if ckernel.compiler() is None:
        pytest.skip("no C compiler: the writer uses repr (tested below)")
    found, why = csvformat.formatter()
    assert found is not None, why
    return found


def from_bits(bits) -> np.ndarray:
    return np.asarray(bits, dtype=np.uint64).view(np.float64)


def neighbours(values: np.ndarray, ulps: int = 1) -> np.ndarray:
    """``values`` and the doubles up to ``ulps`` steps below and above each (finite,
    positive values: one step is one unit of the bit pattern)."""
    bits = values[values > 0].view(np.uint64).astype(np.int64)
    steps = np.arange(-ulps, ulps + 1)
    near = (bits[:, None] + steps[None, :]).ravel()
    near = near[(near > 0) & (near < 0x7FF0000000000000)]
    return near.astype(np.uint64).view(np.float64)


def with_negatives(values: np.ndarray) -> np.ndarray:
    return np.concatenate([values, -values])


def written(native, values: np.ndarray, columns: int = 97) -> list[str]:
    """The texts the C formatter writes for ``values``, in rows of ``columns``."""
    rows = -(-len(values) // columns)
    block = np.full(rows * columns, 1.0)
    block[: len(values)] = values
    text = native.rows(block.reshape(rows, columns)).decode("ascii")
    assert text.endswith("\n") and text.count("\n") == rows
    return text.replace("\n", ",").split(",")[: len(values)]


def assert_as_repr(native, values: np.ndarray) -> None:
    """Each value's text is repr's, and reads back to the value (and its sign)."""
    values = np.asarray(values, dtype=np.float64)
    texts = written(native, values)
    listed = values.tolist()
    expected = list(map(repr, listed))
    if texts != expected:
        wrong = [(v.hex(), t, e) for v, t, e in zip(listed, texts, expected) if t != e]
        raise AssertionError(f"{len(wrong)} of {len(values)} differ from repr, e.g. {wrong[:5]}")
    back = np.array(list(map(float, texts)))
    finite = np.isfinite(values)
    assert np.array_equal(back[finite].view(np.uint64), values[finite].view(np.uint64))
    assert np.array_equal(np.isnan(back), np.isnan(values))


# -- the table and the exponents, against exact rational arithmetic -------------------------

def test_the_table_holds_the_126_leading_bits_of_every_power_of_ten(native):
    lib = native.lib
    lib.csv_power.restype = None
    lib.csv_power.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.POINTER(ctypes.c_uint64),
                              ctypes.POINTER(ctypes.c_uint64), ctypes.POINTER(ctypes.c_int),
                              ctypes.POINTER(ctypes.c_int)]
    hi, lo, r, exact = ctypes.c_uint64(), ctypes.c_uint64(), ctypes.c_int(), ctypes.c_int()
    for k in K_RANGE:
        lib.csv_power(native.tables, k, hi, lo, r, exact)
        scaled = Fraction(10) ** -k * Fraction(2) ** r.value
        g = hi.value << 64 | lo.value
        assert g == math.floor(scaled), k
        assert 2 ** 125 <= g < 2 ** 126, k
        assert bool(exact.value) == (g == scaled), k


def test_the_decimal_exponent_of_every_binade_and_the_shifts_it_needs(native):
    """k = floor(log10(2^q)) (floor(log10(3/4 2^q)) at the bottom of a binade), so that
    the scaled interval is 1 to 10 wide; and the shift e = r - q stays in the 65..127
    the product's three words allow."""
    lib = native.lib
    lib.csv_decimal_exponent.restype = ctypes.c_int
    lib.csv_decimal_exponent.argtypes = [ctypes.c_int, ctypes.c_int]
    lib.csv_power.restype = None
    r = ctypes.c_int()
    hi, lo, exact = ctypes.c_uint64(), ctypes.c_uint64(), ctypes.c_int()
    shifts = set()
    for q in Q_RANGE:
        for irregular in (0, 1) if q > -1074 else (0,):
            k = lib.csv_decimal_exponent(q, irregular)
            width = Fraction(2) ** q * (Fraction(3, 4) if irregular else 1)
            assert Fraction(10) ** k <= width < Fraction(10) ** (k + 1), (q, irregular, k)
            lib.csv_power(native.tables, k, hi, lo, r, exact)
            shifts.add(r.value - q)
    assert min(shifts) >= 65 and max(shifts) <= 127, sorted(shifts)


# -- repr byte for byte ---------------------------------------------------------------------

def test_every_power_of_two_and_its_neighbours(native):
    powers = np.ldexp(1.0, np.arange(-1074, 1024))
    assert_as_repr(native, with_negatives(neighbours(powers, ulps=3)))


def test_the_subnormals_at_their_boundaries(native):
    small = np.arange(1, 5000, dtype=np.uint64)                     # 5e-324 and up
    top = (1 << 52) + np.arange(-5000, 5000, dtype=np.int64)        # around 2^-1022
    powers = np.uint64(1) << np.arange(53, dtype=np.uint64)         # c = 2^j, 2^j +- 1
    around = np.concatenate([powers - np.uint64(1), powers, powers + np.uint64(1)])
    values = from_bits(np.concatenate([small, top.astype(np.uint64), around]))
    assert_as_repr(native, with_negatives(values[values > 0]))


def test_integers_and_the_thresholds_of_the_layout(native):
    rng = np.random.default_rng(53)
    counted = np.arange(0, 200_000, dtype=np.float64)
    up_to_2_53 = rng.integers(0, 2 ** 53, 200_000, endpoint=True).astype(np.float64)
    powers_of_two = np.ldexp(1.0, np.arange(0, 64))
    thresholds = neighbours(np.array([1e15, 1e16, 1e17, 2.0 ** 53, 1e4, 1e-4, 1e-5]),
                            ulps=3000)
    assert_as_repr(native, with_negatives(np.concatenate(
        [counted, up_to_2_53, neighbours(powers_of_two, 2), thresholds])))


def test_every_power_of_ten_and_its_neighbours(native):
    powers = np.array([float(f"1e{k}") for k in range(-323, 309)])
    assert_as_repr(native, with_negatives(neighbours(powers, ulps=20)))


def test_random_bit_patterns(native):
    """1.5 million doubles of any exponent, sign and significand (NaNs included)."""
    rng = np.random.default_rng(20261222)
    assert_as_repr(native, from_bits(rng.integers(0, 2 ** 64, 1_500_000, dtype=np.uint64)))


def test_random_values_in_every_decade(native):
    rng = np.random.default_rng(10)
    decades = np.repeat(np.arange(-323, 308), 300)
    with np.errstate(under="ignore"):  # the lowest decades are subnormal
        values = rng.uniform(1.0, 10.0, len(decades)) * 10.0 ** decades.astype(float)
    assert_as_repr(native, with_negatives(values[values > 0]))


def test_short_significands_and_the_ties_between_two_closest(native):
    """Doubles of 1 to 53 significant bits: exact decimals, and the values whose two
    closest shortest texts are equally near (repr takes the even last digit), e.g.
    1 + 2^-17 = 10000076293945312.5e-16 -> 1.0000076293945312."""
    rng = np.random.default_rng(17)
    bits = rng.integers(0, 2 ** 64, 400_000, dtype=np.uint64) & np.uint64(0x7FFFFFFFFFFFFFFF)
    kept = rng.integers(0, 53, len(bits)).astype(np.uint64)
    bits &= ~((np.uint64(1) << (np.uint64(52) - kept)) - np.uint64(1))
    values = from_bits(bits)
    values = values[np.isfinite(values)]
    assert repr(1 + 2.0 ** -17) == "1.0000076293945312"
    assert_as_repr(native, np.concatenate([values, [1 + 2.0 ** -17, 1 + 3 * 2.0 ** -17]]))


def test_the_special_values(native):
    negative_nan = from_bits([0xFFF8000000000001])[0]
    values = np.array([math.nan, negative_nan, math.inf, -math.inf, 0.0, -0.0, 5e-324,
                       -5e-324, 1.7976931348623157e308, 2.2250738585072014e-308,
                       2.225073858507201e-308, 1e-320, 0.1, 1 / 3, 123.456, 1e22, 1e23])
    assert written(native, values)[:6] == ["nan", "nan", "inf", "-inf", "0.0", "-0.0"]
    assert_as_repr(native, values)


def test_the_exact_comparisons_agree_with_the_table(native):
    """The big-integer path (taken only should the 126-bit product not decide) writes
    what repr writes, on values of every binade."""
    rng = np.random.default_rng(5)
    powers = neighbours(np.ldexp(1.0, np.arange(-1074, 1024, 7)), ulps=1)
    values = np.concatenate([powers, from_bits(rng.integers(0, 0x7FF0000000000000, 20_000,
                                                            dtype=np.uint64)),
                             [1 + 2.0 ** -17, 5e-324, 1e23]])
    for value in values.tolist():
        assert native.repr(value, exact=True) == native.repr(value) == repr(value), value.hex()


def test_the_portable_build_writes_the_same(native, tmp_path):
    """C99 only: 64 x 64 -> 128 bit products by 32-bit halves (compilers without
    __int128), digits stored byte by byte (machines not known to be little-endian), the
    digits counted without builtins."""
    source = tmp_path / "csvformat_portable.c"
    source.write_text("#define CSVFORMAT_PORTABLE\n" + csvformat.SOURCE.read_text())
    portable = csvformat.NativeFormatter(ctypes.CDLL(str(ckernel.build_library(source,
                                                                               tmp_path))))
    rng = np.random.default_rng(128)
    values = np.concatenate([from_bits(rng.integers(0, 2 ** 64, 300_000, dtype=np.uint64)),
                             neighbours(np.ldexp(1.0, np.arange(-1074, 1024)))])
    block = values[: len(values) // 50 * 50].reshape(-1, 50)
    assert portable.rows(block) == native.rows(block) == format_rows_repr(block).encode()


# -- whole blocks and the writer ------------------------------------------------------------

def edge_values() -> np.ndarray:
    return np.array([0.0, -0.0, math.nan, math.inf, -math.inf, 5e-324, -5e-324,
                     2.2250738585072014e-308, 1.7976931348623157e308, 1e15, 1e16, 1e-4,
                     1e-5, 0.1, 2.0 ** 53, 9999999999999998.0, 1 + 2.0 ** -17])


@pytest.mark.parametrize("shape", [(1, 1), (1, 105), (300, 1), (513, 7), (3, 104)])
def test_blocks_are_written_as_format_rows_repr_writes_them(native, shape):
    rng = np.random.default_rng(shape[0] * 1000 + shape[1])
    size = shape[0] * shape[1]
    values = np.concatenate([edge_values(), from_bits(rng.integers(0, 2 ** 64, size,
                                                                   dtype=np.uint64)),
                             rng.standard_normal(size) * 10.0 ** rng.integers(-12, 12, size)])
    block = rng.permutation(values)[:size].reshape(shape)
    assert native.rows(block) == format_rows_repr(block).encode("ascii")
    assert format_rows_bytes(block) == format_rows_repr(block).encode("ascii")
    assert format_rows(np.asfortranarray(block)) == format_rows_repr(block)  # any layout
    assert format_rows(block[::2]) == format_rows_repr(np.ascontiguousarray(block[::2]))


def test_empty_blocks(native):
    assert native.rows(np.empty((0, 5))) == b"" == format_rows_bytes(np.empty((0, 5)))
    assert format_rows(np.empty((2, 0))) == format_rows_repr(np.empty((2, 0)))


def write_both_ways(folder, table, time):
    """A streamed file and write_csv's, and the text that repr gives."""
    names = [f"c{j}" for j in range(table.shape[1])]
    stream = CsvStream(folder / "streamed.csv", names)
    for t, row in zip(time, table):
        stream.write(float(t), row)
    stream.finish()
    write_csv(folder / "whole.csv", names, time, table)
    block = np.column_stack([time, table])
    expected = header_line(names) + format_rows_repr(block)
    return (folder / "streamed.csv").read_bytes(), (folder / "whole.csv").read_bytes(), expected


def test_without_the_library_the_writer_falls_back_to_repr_with_the_same_bytes(
        tmp_path, monkeypatch, caplog):
    """No compiler (or a library that does not load): one note, then repr, byte for byte
    what the C formatter writes."""
    rng = np.random.default_rng(99)
    n = CsvStream.BLOCK_ROWS + 40
    table = np.concatenate([rng.standard_normal((n, 6)) * 1e-5,
                            np.tile(edge_values()[:6], (n, 1))], axis=1)
    time = np.arange(n) * 0.06
    (tmp_path / "c").mkdir()
    (tmp_path / "repr").mkdir()
    with_c = write_both_ways(tmp_path / "c", table, time)
    csvformat.formatter.cache_clear()
    try:
        with monkeypatch.context() as patched, \
                caplog.at_level(logging.INFO, logger="ssp.cosim.csvformat"):
            patched.setattr(ckernel, "load", lambda source: (None, "no C compiler found"))
            without = write_both_ways(tmp_path / "repr", table, time)
            format_rows(table)
            assert csvformat.formatter() == (None, "no C compiler found")
    finally:
        csvformat.formatter.cache_clear()
    notes = [r.getMessage() for r in caplog.records if r.name == "ssp.cosim.csvformat"]
    assert notes == ["compiled CSV formatter unavailable (no C compiler found); writing "
                     "floats with repr"]
    expected = with_c[2].encode("ascii")
    assert without[:2] == (expected, expected)
    if ckernel.compiler() is not None:
        assert csvformat.formatter()[0] is not None
        assert with_c[:2] == (expected, expected)


@pytest.mark.integration
@pytest.mark.slow
def test_the_paper_run_writes_what_repr_writes(riser_folder, tmp_path, capsys, monkeypatch):
    """``riser-cosim run --out``: the file the C formatter wrote is, byte for byte, the
    header and repr's text of the values it holds; run again without the library, the
    same file."""
    from ssp.cli import main

    riser = riser_folder("riser_csv")
    out = tmp_path / "paper.csv"
    assert main(["run", str(riser), "--out", str(out)]) == 0, capsys.readouterr().err
    names, block = read_csv(out)
    assert block.shape == (3334, 104)
    assert out.read_bytes() == (header_line(names) + format_rows_repr(block)).encode("ascii")
    again = tmp_path / "paper_repr.csv"
    # the writer's formatter only: the cores' kernels (in this process) stay compiled
    monkeypatch.setattr(csvformat, "formatter", lambda: (None, "no C compiler found"))
    assert main(["run", str(riser), "--out", str(again)]) == 0, capsys.readouterr().err
    assert again.read_bytes() == out.read_bytes()
