"""The one result writer: new O_EXCL temporaries that never follow a symlink, whole files
renamed over the target, the checks of every output before work starts, and a full disk
that keeps the rows written as ``<out>.partial``."""
import errno
import os
import subprocess
import threading

import numpy as np
import pytest

from ssp.cli import main
from ssp.cosim import files, observers
from ssp.cosim.files import WriteError, atomic_file, check_outputs, check_writable, write_text
from ssp.cosim.observers import CsvStream, read_csv
from ssp.errors import UserError
from systems import one_error, write_loop_ssd


@pytest.fixture
def loop(tmp_path, test_fmus, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return write_loop_ssd(tmp_path / "sys", test_fmus)



# -- symlinks and temporaries ------------------------------------------------------------

def test_a_symlink_at_the_partial_name_is_replaced_never_followed(tmp_path):
    precious = tmp_path / "paper.ssv"
    precious.write_text("<ssv/>\n")
    (tmp_path / "r.csv.partial").symlink_to(precious)
    stream = CsvStream(tmp_path / "r.csv", ["a"])
    stream.write(0.0, np.array([1.0]))
    stream.finish()
    assert precious.read_text() == "<ssv/>\n"
    assert (tmp_path / "r.csv").read_text() == "time,a\n0.0,1.0\n"


def test_run_with_a_planted_partial_symlink_leaves_its_target_alone(capsys, loop, tmp_path):
    precious = tmp_path / "paper.ssv"
    precious.write_text("<ssv/>\n")
    (tmp_path / "r.csv.partial").symlink_to(precious)
    assert main(["run", str(loop), "--out", str(tmp_path / "r.csv")]) == 0
    capsys.readouterr()
    assert precious.read_text() == "<ssv/>\n"
    assert len(read_csv(tmp_path / "r.csv")[1]) == 21


def test_a_temporary_is_created_exclusively_and_without_following_links(tmp_path,
                                                                        monkeypatch):
    opened = []
    real = files.os.open

    def recording(path, flags, *args):
        opened.append(flags)
        return real(path, flags, *args)
    monkeypatch.setattr(files.os, "open", recording)
    write_text(tmp_path / "t.json", "{}\n")
    assert opened[0] & os.O_EXCL and opened[0] & os.O_NOFOLLOW and opened[0] & os.O_CREAT
    assert (tmp_path / "t.json").read_text() == "{}\n"


def test_the_written_file_is_fsynced_before_it_is_renamed(tmp_path, monkeypatch):
    events = []
    real_fsync, real_replace = files.os.fsync, files.os.replace
    monkeypatch.setattr(files.os, "fsync", lambda fd: (events.append("fsync"), real_fsync(fd)))
    monkeypatch.setattr(files.os, "replace",
                        lambda a, b: (events.append("replace"), real_replace(a, b)))
    write_text(tmp_path / "m.md", "x\n")
    assert events[:2] == ["fsync", "replace"]


def test_a_failed_block_leaves_neither_target_nor_temporary(tmp_path):
    with pytest.raises(RuntimeError), atomic_file(tmp_path / "r.json") as f:
        f.write("half")
        raise RuntimeError("stop")
    assert list(tmp_path.iterdir()) == []


# -- concurrent writers ------------------------------------------------------------------

def test_two_streams_to_one_target_never_mix_rows_and_the_last_finished_wins(tmp_path):
    target = tmp_path / "c.csv"
    first, second = CsvStream(target, ["a"]), CsvStream(target, ["a"])
    for k in range(2000):  # interleaved, as two runs started together
        first.write(k * 0.1, np.array([1.0]))
        second.write(k * 0.1, np.array([2.0]))
        if k % 500 == 0:
            first.flush()
            second.flush()
    first.finish()
    assert np.all(read_csv(target)[1][:, 1] == 1.0) and len(read_csv(target)[1]) == 2000
    second.finish()
    text = target.read_bytes()
    assert b"\0" not in text
    names, data = read_csv(target)
    assert len(data) == 2000 and np.all(data[:, 1] == 2.0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.csv"]


@pytest.mark.slow
def test_two_runs_at_once_to_one_out_both_succeed_with_whole_files(loop, tmp_path):
    out = tmp_path / "c.csv"
    env = {**os.environ, "PYTHONPATH": os.environ.get("PYTHONPATH", "")}
    command = ["python", "-m", "ssp.cli", "run", str(loop), "--stop", "2000", "--out", str(out)]
    runs = [subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             env=env, cwd=os.getcwd()) for _ in range(2)]
    results = [run.communicate(timeout=300) for run in runs]
    assert [run.returncode for run in runs] == [0, 0], results
    data = read_csv(out)[1]
    assert len(data) == 20001 and b"\0" not in out.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith("c.csv")) == ["c.csv"]


# -- checks before the work --------------------------------------------------------------

def test_an_output_that_is_an_input_by_another_name_is_refused(tmp_path):
    scenario = tmp_path / "s.json"
    scenario.write_text("{}")
    (tmp_path / "link.json").symlink_to(scenario)
    os.link(scenario, tmp_path / "hard.json")
    for name in ("s.json", "link.json", "hard.json"):
        with pytest.raises(UserError, match=r"is one of the run's own inputs"):
            check_writable(tmp_path / name, "--out", [scenario])
    assert check_writable(tmp_path / "other.json", "--out", [scenario])


def test_two_outputs_of_one_command_may_not_be_one_file(tmp_path):
    with pytest.raises(UserError) as info:
        check_outputs([("--out", tmp_path / "metrics.csv"),
                       ("the report", tmp_path / "sub" / ".." / "metrics.csv")])
    assert str(info.value).startswith(f"the report {tmp_path}/sub/../metrics.csv: the "
                                      f"command writes {tmp_path}/metrics.csv (--out) too")


def test_an_output_that_is_a_device_is_refused(tmp_path):
    (tmp_path / "null.csv").symlink_to("/dev/null")
    with pytest.raises(UserError, match="not a regular file"):
        check_writable(tmp_path / "null.csv", "--out")


def test_tune_refuses_to_overwrite_its_scenario_before_any_run(capsys, loop, tmp_path,
                                                               monkeypatch):
    from ssp.riser import tune
    scenario = tmp_path / "s.json"
    scenario.write_text('{"events": []}\n')
    monkeypatch.setattr(tune, "tune", lambda *a, **k: pytest.fail("tuning started"))
    status, line = one_error(capsys, ["tune", "--scenario", str(scenario), "--tune",
                                      "P_d=1e-5:1e-3", "--workers", "0", "--no-build",
                                      "--out", str(scenario)])
    assert status == 2 and "--out" in line and "s.json" in line and "own inputs" in line
    assert scenario.read_text() == '{"events": []}\n'


def test_tune_out_under_a_file_is_refused_before_any_run(capsys, loop, tmp_path,
                                                         monkeypatch):
    from ssp.riser import tune
    (tmp_path / "paper.ssv").write_text("<ssv/>")
    monkeypatch.setattr(tune, "tune", lambda *a, **k: pytest.fail("tuning started"))
    status, line = one_error(capsys, ["tune", "--tune", "P_d=1e-5:1e-3", "--workers", "0",
                                      "--no-build", "--out",
                                      str(tmp_path / "paper.ssv" / "t.json")])
    assert status == 2 and line.endswith("paper.ssv is a file, not a folder"), line


def test_compare_refuses_a_variant_whose_csv_is_the_metrics_table(capsys, loop, tmp_path,
                                                                  test_fmus):
    import shutil
    metrics_fmu = tmp_path / "metrics.fmu"
    shutil.copy(test_fmus["gain"], metrics_fmu)
    out = tmp_path / "cmp"
    status, line = one_error(capsys, ["compare", str(loop), "--no-plots", "--swap",
                                      f"gain={metrics_fmu}", "--out", str(out)])
    assert status == 2 and "metrics.csv" in line, line
    assert not (out / "metrics.csv").exists()


# -- a full disk ---------------------------------------------------------------------------

def _fail_writes_after(monkeypatch, budget: int):
    """os.write in the observers gives ENOSPC once ``budget`` bytes are written."""
    real = observers.os.write
    state = {"left": budget}

    def write(fd, data):
        if state["left"] <= 0:
            raise OSError(errno.ENOSPC, "No space left on device")
        n = min(len(data), state["left"])
        state["left"] -= n
        return real(fd, bytes(data[:n]))
    monkeypatch.setattr(observers.os, "write", write)


def test_a_full_disk_keeps_the_whole_rows_as_partial_and_names_the_time(tmp_path,
                                                                        monkeypatch):
    target = tmp_path / "r.csv"
    _fail_writes_after(monkeypatch, len("time,a\n") + 3 * len("0.1,1.0\n") + 4)
    stream = CsvStream(target, ["a"])
    for k in range(10):
        stream.write(k / 10, np.array([1.0]))
    with pytest.raises(WriteError) as info:
        stream.finish()
    partial = tmp_path / "r.csv.partial"
    assert str(info.value) == (f"cannot write {target}: No space left on device; the rows "
                               f"up to t = 0.2 s are kept in {partial}")
    assert partial.read_text() == "time,a\n0.0,1.0\n0.1,1.0\n0.2,1.0\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv.partial"]


def test_a_full_disk_before_any_row_keeps_nothing(tmp_path, monkeypatch):
    _fail_writes_after(monkeypatch, 3)
    with pytest.raises(WriteError, match="no rows were written"):
        CsvStream(tmp_path / "r.csv", ["a"])
    assert list(tmp_path.iterdir()) == []


@pytest.fixture
def small_disk(tmp_path):
    """A 64 KiB tmpfs (as root), else the test is skipped."""
    mount = tmp_path / "small"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mount)],
                          capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs: {done.stderr.decode().strip()}")
    yield mount
    subprocess.run(["umount", str(mount)], check=True)


def test_run_on_a_full_disk_keeps_the_rows_and_says_where(capsys, loop, small_disk):
    out = small_disk / "r.csv"
    status, line = one_error(capsys, ["run", str(loop), "--stop", "2000", "--out", str(out)])
    assert status == 2
    assert line.startswith(f"riser-cosim: error: cannot write {out}: No space left on "
                           f"device; the rows up to t = ")
    assert line.endswith(f" s are kept in {out}.partial")
    reached = float(line.split("t = ")[1].split(" s")[0])
    names, data = read_csv(small_disk / "r.csv.partial")
    assert 100 < len(data) < 20001 and data[-1, 0] == pytest.approx(reached, rel=1e-5)
    assert sorted(p.name for p in small_disk.iterdir()) == ["r.csv.partial"]


def test_a_concurrent_writer_thread_sees_a_whole_file_or_none(tmp_path):
    target = tmp_path / "t.json"
    seen, stop = set(), threading.Event()

    def read():
        while not stop.is_set():
            if target.exists():
                seen.add(target.read_text())
    reader = threading.Thread(target=read)
    reader.start()
    for k in range(200):
        write_text(target, f"{k}\n" * 500)
    stop.set()
    reader.join()
    assert seen and all(text.count("\n") == 500 and len(set(text.splitlines())) == 1
                        for text in seen)


def test_build_controller_refuses_an_out_that_is_its_script(capsys, tmp_path):
    script = tmp_path / "c.py"
    script.write_text("x = 1\n")
    (tmp_path / "c.fmu").symlink_to(script)
    status, line = one_error(capsys, ["build-controller", str(script), "--out",
                                      str(tmp_path / "c.fmu")])
    assert status == 2 and "is one of the run's own inputs" in line, line
    assert script.read_text() == "x = 1\n"


# -- full blocks formatted on a thread of their own ----------------------------------

def _stream_rows(target, n_rows: int, seed: int = 3):
    values = np.random.default_rng(seed).standard_normal((n_rows, 4)) * 1e3
    stream = CsvStream(target, ["a", "b", "c", "d"])
    for k, row in enumerate(values):
        stream.write(k * 0.06, row)
    return stream


@pytest.mark.skipif(observers.csvformat.formatter()[0] is None,
                    reason="no C formatter here: blocks are formatted in the stream's thread")
def test_blocks_formatted_on_the_thread_give_the_same_bytes(tmp_path, monkeypatch):
    n = 3 * CsvStream.BLOCK_ROWS + 17  # three full blocks on the thread, the rest here
    submitted = []
    real = observers.BlockFormatter.submit
    monkeypatch.setattr(observers.BlockFormatter, "submit",
                        lambda self, block: submitted.append(1) or real(self, block))
    threaded = _stream_rows(tmp_path / "threaded.csv", n).finish()
    monkeypatch.setattr(observers, "BlockFormatter", None)
    monkeypatch.setattr(observers.csvformat, "formatter", lambda: (None, "off"))
    here = _stream_rows(tmp_path / "here.csv", n).finish()
    assert len(submitted) == 3
    assert threaded.read_bytes() == here.read_bytes()
    names, table = read_csv(threaded)
    assert names == ["a", "b", "c", "d"] and table.shape == (n, 5)


@pytest.mark.skipif(observers.csvformat.formatter()[0] is None,
                    reason="no C formatter here: no formatting thread")
def test_an_error_on_the_formatting_thread_reaches_the_run(tmp_path, monkeypatch):
    def broken(block):
        raise MemoryError("no room for the lines")

    monkeypatch.setattr(observers, "format_rows_bytes", broken)
    stream = CsvStream(tmp_path / "r.csv", ["a"])
    for k in range(CsvStream.BLOCK_ROWS):
        stream.write(k / 10, np.array([1.0]))
    with pytest.raises(MemoryError, match="no room for the lines"):
        stream.flush()
    stream.discard()


@pytest.mark.parametrize("end", ["finish", "discard"])
def test_a_finished_or_discarded_stream_leaves_no_thread(tmp_path, end):
    stream = _stream_rows(tmp_path / "r.csv", 2 * CsvStream.BLOCK_ROWS)
    getattr(stream, end)()
    assert [t.name for t in threading.enumerate() if t.name == "csv-format"] == []
