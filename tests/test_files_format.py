"""The row formatting of whole blocks: every value's text is repr(float)'s, so it reads
back exactly (float(text) == value) and the riser's CSVs stay byte-identical."""
import math

import numpy as np

from ssp.cosim.observers import (CsvStream, format_rows, format_rows_bytes, read_csv, row_line,
                                 write_csv)

SPECIAL = [0.0, -0.0, 1.0, -1.0, 0.1, 0.3, 1 / 3, 2.0 ** 53, 2.0 ** 53 + 2, 2.0 ** 63,
           1e15, 1e16, 9999999999999998.0, 12345678901234567.0, 1e22, 1e23, 1e-4, 1e-5,
           0.0001234, 1.5e-7, 5e-324, -5e-324, 2.2250738585072009e-308,
           2.2250738585072014e-308, 1e308, 1.7976931348623157e308, -1.7976931348623157e308,
           1e100, 1e-100, 123.456, 100.0, 7.0, -42.0, 1e-320]


def random_doubles(rng, n: int) -> np.ndarray:
    """Doubles of every kind: random bit patterns (any exponent, subnormals, NaNs),
    integers, and values of ordinary magnitude."""
    bits = rng.integers(0, 2 ** 64, size=n, dtype=np.uint64).view(np.float64)
    subnormal = rng.integers(1, 2 ** 52, size=n // 8, dtype=np.uint64).view(np.float64)
    integers = rng.integers(-2 ** 62, 2 ** 62, size=n // 8).astype(np.float64)
    ordinary = rng.standard_normal(n // 8) * 10.0 ** rng.integers(-8, 9, n // 8)
    return np.concatenate([bits, subnormal, -subnormal, integers, ordinary, SPECIAL])


def texts(block: np.ndarray) -> list[str]:
    return format_rows(block).replace("\n", ",").rstrip(",").split(",")


def test_every_value_reads_back_exactly_and_as_repr_writes_it():
    rng = np.random.default_rng(20261222)
    values = random_doubles(rng, 400_000)
    values = values[: len(values) // 100 * 100]
    written = texts(values.reshape(-1, 100))
    assert len(written) == len(values)
    for value, text in zip(values.tolist(), written):
        assert text == repr(value), (value, text)
        if math.isfinite(value):
            assert float(text) == value and math.copysign(1, float(text)) == math.copysign(1, value)


def test_the_special_values_and_non_finite_ones():
    values = np.array([SPECIAL + [math.inf, -math.inf, math.nan]])
    assert texts(values) == [repr(v) for v in values[0].tolist()]
    assert texts(values)[-3:] == ["inf", "-inf", "nan"]


def test_rows_end_with_newlines_and_values_are_comma_separated():
    block = np.array([[0.0, 1.5, -2.0], [0.1, 3e-9, 4e20]])
    assert format_rows(block) == "0.0,1.5,-2.0\n0.1,3e-09,4e+20\n"
    assert format_rows_bytes(block) == format_rows(block).encode("ascii")
    assert format_rows(np.empty((0, 3))) == ""
    assert format_rows(np.array([[2.5]])) == "2.5\n"  # time only


def test_the_text_is_the_former_writers_row_by_row():
    rng = np.random.default_rng(7)
    block = np.column_stack([np.arange(300) * 0.06, random_doubles(rng, 24_000)[:300 * 80]
                             .reshape(300, 80)])
    former = "".join(row_line(row[0], row[1:]) for row in block.tolist())
    assert format_rows(block) == former
    assert format_rows(np.asfortranarray(block)) == former  # any memory order
    assert format_rows(block[::2]) == "".join(row_line(r[0], r[1:]) for r in block[::2].tolist())


def test_a_stream_and_write_csv_write_the_same_bytes(tmp_path):
    rng = np.random.default_rng(3)
    n = CsvStream.BLOCK_ROWS * 2 + 7  # whole blocks and a part
    time = np.arange(n) * 0.06
    table = rng.standard_normal((n, 5)) * 1e-5
    stream = CsvStream(tmp_path / "a.csv", list("abcde"))
    for t, row in zip(time, table):
        stream.write(float(t), row)
    stream.finish()
    write_csv(tmp_path / "b.csv", list("abcde"), time, table)
    former = "time,a,b,c,d,e\n" + "".join(row_line(t, r) for t, r in zip(time.tolist(),
                                                                           table.tolist()))
    assert (tmp_path / "a.csv").read_text() == (tmp_path / "b.csv").read_text() == former
    names, data = read_csv(tmp_path / "a.csv")
    assert names == list("abcde") and np.array_equal(data[:, 1:], table)
