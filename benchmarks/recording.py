"""What recording costs: the paper scenario run with every output recorded at every step
against --interval and --record (only the connected outputs read between recorded
points), in the same process, medians of repeats; then what writing the CSV of the
default recording costs against the run (CPU seconds of its steps, same process), for
the writer (the C formatter of whole blocks, ssp/cosim/csvformat.c), its fallback (repr
of whole blocks) and the other ways of formatting its rows, each checked to give the
former writer's text byte for byte, in seconds and nanoseconds per value; last, the C
formatter against repr on what the stream keeps (the bytes of each block), same process.

    python -m benchmarks.recording [--repeat 5] [--interval 1.2] [--record 'plant.tip_*']
                                   [--only recording|csv]
"""
from __future__ import annotations

import argparse
import csv
import io
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from ssp import Settings, load_system, simulate
from ssp.cosim import csvformat
from ssp.cosim.observers import CsvStream, format_rows_repr, header_line, row_line
from ssp.riser import builds


def timed(system, settings) -> tuple[float, float]:
    wall, cpu = time.perf_counter(), time.process_time()
    simulate(system, settings)
    return time.perf_counter() - wall, time.process_time() - cpu


def recording(system, args) -> None:
    runs = {"every output, every step": Settings(progress=False),
            f"--interval {args.interval:g}": Settings(progress=False, interval=args.interval),
            f"--interval {args.interval:g} --record {args.record}":
                Settings(progress=False, interval=args.interval, record=(args.record,))}
    results = {name: [] for name in runs}
    for _ in range(args.repeat):
        for name, settings in runs.items():
            results[name].append(timed(system, settings))
    base = statistics.median(c for _, c in results["every output, every step"])
    print(f"paper scenario, 200 s, whole runs; medians of {args.repeat}; "
          f"load average {os.getloadavg()[0]:.2f}")
    print(f"{'recording':<44} {'wall s':>8} {'cpu s':>8} {'cpu ratio':>10}")
    for name, values in results.items():
        wall = statistics.median(w for w, _ in values)
        cpu = statistics.median(c for _, c in values)
        print(f"{name:<44} {wall:8.3f} {cpu:8.3f} {cpu / base:10.2f}")


# -- writing the CSV -------------------------------------------------------------------------

def rows_former(names, block: np.ndarray) -> str:
    """The former writer: one ``repr`` join per row."""
    return header_line(names) + "".join(row_line(row[0], row[1:]) for row in block.tolist())


def rows_csv_module(names, block: np.ndarray) -> str:
    """The csv module over the rows as lists (it writes a float as ``repr``)."""
    buffer = io.StringIO()
    buffer.write(header_line(names))
    csv.writer(buffer, lineterminator="\n").writerows(block.tolist())
    return buffer.getvalue()


def in_blocks(format_block):
    def rows(names, block: np.ndarray) -> str:
        step = CsvStream.BLOCK_ROWS
        return header_line(names) + "".join(format_block(block[i:i + step])
                                            for i in range(0, len(block), step))
    return rows


rows_repr_blocks = in_blocks(format_rows_repr)  # repr of blocks as nested lists (fallback)


def streamed(names, block: np.ndarray, folder: Path) -> None:
    """What a run with --out does: a CsvStream fed row by row, finished (fsync, rename)."""
    stream = CsvStream(folder / "r.csv", names)
    index = np.arange(1, block.shape[1])
    for row in block:  # as a CsvWriter does: the values taken from the signal vector
        stream.write_from(row[0], row, index)
    stream.finish()


def best_cpu(function, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        cpu = time.process_time()
        function()
        times.append(time.process_time() - cpu)
    return min(times)


def csv_costs(system, args) -> None:
    settings = Settings(progress=False)
    run_cpu = statistics.median(timed(system, settings)[1] for _ in range(args.repeat))
    recorder = simulate(system, settings)
    block = np.column_stack([recorder.time, recorder.table()])
    names = recorder.names
    expected = rows_former(names, block)
    ways = {"rows one by one, repr joined (former)": lambda: rows_former(names, block),
            "csv module over row lists": lambda: rows_csv_module(names, block),
            "repr of blocks of rows (the fallback)": lambda: rows_repr_blocks(names, block)}
    native, why = csvformat.formatter()
    if native is not None:
        rows_c_blocks = in_blocks(lambda rows: native.rows(rows).decode("ascii"))
        ways["C formatter of blocks of rows (the writer)"] = lambda: rows_c_blocks(names, block)
    else:
        print(f"no C formatter: {why}")
    for name, way in ways.items():
        assert way() == expected, f"{name}: not the former text"
    former = best_cpu(ways["rows one by one, repr joined (former)"], args.repeat)
    values = block.size
    print(f"\nwriting the CSV of the default recording: {block.shape[0]} rows x "
          f"{block.shape[1]} columns ({len(expected) / 1e6:.1f} MB); the run: "
          f"{run_cpu:.3f} cpu s (median of {args.repeat}); best of {args.repeat}")
    print(f"{'formatting':<44} {'cpu s':>8} {'ns/value':>9} {'/ former':>9} {'/ run':>7}")
    cpus = {}
    for name, way in ways.items():
        cpus[name] = cpu = best_cpu(way, args.repeat)
        print(f"{name:<44} {cpu:8.4f} {cpu / values * 1e9:9.1f} {cpu / former:9.2f} "
              f"{cpu / run_cpu:7.3f}")
    with tempfile.TemporaryDirectory() as folder:
        cpu = best_cpu(lambda: streamed(names, block, Path(folder)), args.repeat)
        assert (Path(folder) / "r.csv").read_text() == expected
    print(f"{'the stream of a run (rows fed one by one)':<44} {cpu:8.4f} "
          f"{cpu / values * 1e9:9.1f} {cpu / former:9.2f} {cpu / run_cpu:7.3f}")
    if native is None:
        return
    # what the stream keeps: the bytes of each block, never joined into one text (a text
    # of megabytes costs its page faults, in every way above alike)
    step = CsvStream.BLOCK_ROWS
    chunks = {"repr": lambda: [format_rows_repr(block[i:i + step]).encode("ascii")
                               for i in range(0, len(block), step)],
              "C": lambda: [native.rows(block[i:i + step]) for i in range(0, len(block), step)]}
    body = expected[len(header_line(names)):].encode("ascii")
    assert all(b"".join(way()) == body for way in chunks.values())
    fallback, writer = (best_cpu(chunks[name], args.repeat) for name in ("repr", "C"))
    print(f"bytes of each block, as the stream keeps them: C formatter {writer:.4f} cpu s, "
          f"repr {fallback:.4f}: {writer / values * 1e9:.1f} / {fallback / values * 1e9:.1f} "
          f"ns per value, C / repr {writer / fallback:.3f}, C / run {writer / run_cpu:.3f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--interval", type=float, default=1.2)
    parser.add_argument("--record", default="plant.tip_*")
    parser.add_argument("--only", choices=("recording", "csv"))
    args = parser.parse_args()
    system = builds.ensure_built(load_system(builds.DEFAULT_SSD,
                                             fallbacks=(builds.fmus_folder(),)))
    timed(system, Settings(progress=False, stop=6.0))  # warm up: imports, libraries
    if args.only != "csv":
        recording(system, args)
    if args.only != "recording":
        csv_costs(system, args)


if __name__ == "__main__":
    main()
