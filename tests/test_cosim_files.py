"""Result files: folders made on the way, the streamed partial file and its flushes."""
import os
from pathlib import Path

import numpy as np
import pytest

from ssp.cosim import observers
from ssp.cosim.files import ensure_folder, write_text
from ssp.cosim.observers import CsvStream, read_csv
from ssp.errors import UserError


def test_ensure_folder_makes_the_parents_and_names_a_file_in_the_way(tmp_path):
    deep = tmp_path / "a" / "b" / "c"
    assert ensure_folder(deep) == deep and deep.is_dir()
    assert ensure_folder(deep) == deep  # again: nothing to do
    (tmp_path / "f").write_text("x")
    with pytest.raises(UserError, match=rf"cannot write into {tmp_path}/f/g: "
                                        rf"{tmp_path}/f is a file, not a folder$"):
        ensure_folder(tmp_path / "f" / "g")


def test_write_text_makes_its_folder_and_writes_the_text_as_given(tmp_path):
    target = tmp_path / "x" / "y" / "r.txt"
    assert write_text(target, "a\nb é\n") == target
    assert target.read_bytes() == "a\nb é\n".encode("utf-8")
    assert [p.name for p in target.parent.iterdir()] == ["r.txt"]


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_a_stream_writes_whole_rows_every_flush_interval(tmp_path, monkeypatch):
    clock = Clock()
    monkeypatch.setattr(observers.time, "monotonic", clock)
    target = tmp_path / "new" / "deeper" / "r.csv"
    stream = CsvStream(target, ["a", "b"])
    partial = stream.temporary  # r.csv.<random>.partial, beside the target
    assert partial.parent == tmp_path / "new" / "deeper"
    assert partial.name.startswith("r.csv.") and partial.name.endswith(".partial")
    assert partial.read_text() == "time,a,b\n"  # the header at once
    stream.write(0.0, np.array([1.0, 2.0]))
    clock.now += observers.FLUSH_SECONDS - 0.01
    stream.write(0.1, np.array([3.0, 4.0]))
    assert partial.read_text() == "time,a,b\n"  # not yet
    clock.now += 0.01  # exactly the interval since the start
    stream.write(0.2, np.array([5.0, 6.0]))
    assert len(partial.read_text().splitlines()) == 4
    clock.now += observers.FLUSH_SECONDS / 2  # the interval counts from that flush
    stream.write(0.3, np.array([7.0, 8.0]))
    assert len(partial.read_text().splitlines()) == 4
    assert stream.finish() == target and not partial.exists()
    names, data = read_csv(target)
    assert names == ["a", "b"] and data.tolist() == [[0.0, 1.0, 2.0], [0.1, 3.0, 4.0],
                                                     [0.2, 5.0, 6.0], [0.3, 7.0, 8.0]]


def test_a_discarded_stream_leaves_nothing(tmp_path):
    stream = CsvStream(tmp_path / "r.csv", ["a"])
    stream.write(0.0, np.array([1.0]))
    stream.temporary.unlink()  # gone already (a user's clean-up): discard still ends quietly
    stream.discard()
    assert list(tmp_path.iterdir()) == []


def test_a_result_file_is_written_under_a_hidden_csv_tmp_name_beside_it(tmp_path,
                                                                        monkeypatch):
    from ssp.cosim import files
    renamed = []
    replace = files.os.replace

    def recording(src, dst):
        renamed.append((src, dst))
        replace(src, dst)
    monkeypatch.setattr(files.os, "replace", recording)
    target = tmp_path / "r.csv"
    observers.write_csv(target, ["a"], np.array([0.0, 0.5]), np.array([[1.0], [2.0]]))
    (src, dst), = renamed
    assert dst == target and Path(src).parent == tmp_path
    assert Path(src).name.startswith(".r.csv.") and Path(src).name.endswith(".csv.tmp")
    assert target.read_bytes() == b"time,a\n0.0,1.0\n0.5,2.0\n"


def test_the_umask_is_read_without_changing_it(monkeypatch):
    from ssp.cosim import files
    old = os.umask(0o027)
    try:
        def refused(mask):
            raise AssertionError("the umask was changed")
        with monkeypatch.context() as m:
            m.setattr(files.os, "umask", refused)
            assert files._umask() == 0o027  # read from /proc/self/status
        def unreadable(*args, **kwargs):  # no /proc (another system)
            raise OSError("no such file")
        monkeypatch.setattr(files, "open", unreadable, raising=False)
        assert files._umask() == 0o027  # the fallback sets it and puts it back
        assert os.umask(0o027) == 0o027
        assert files.default_mode() == 0o640
    finally:
        os.umask(old)


def test_ensure_folder_names_an_error_it_cannot_place(tmp_path, monkeypatch):
    def refuse(self, *args, **kwargs):
        raise PermissionError(13, "Permission denied")
    monkeypatch.setattr(Path, "mkdir", refuse)
    with pytest.raises(UserError) as info:
        ensure_folder(tmp_path / "x")
    assert str(info.value) == f"cannot make the folder {tmp_path}/x: Permission denied"

    def exists(self, *args, **kwargs):  # nothing in the way is found: the folder named
        raise FileExistsError(17, "File exists")
    monkeypatch.setattr(Path, "mkdir", exists)
    with pytest.raises(UserError) as info:
        ensure_folder(tmp_path / "y")
    assert str(info.value) == (f"cannot write into {tmp_path}/y: {tmp_path}/y is a file, "
                               "not a folder")


def test_check_writable_refuses_a_folder_for_a_file_and_a_file_for_a_folder(tmp_path):
    from ssp.cosim.files import check_writable
    (tmp_path / "f").write_text("x")
    with pytest.raises(UserError) as info:
        check_writable(tmp_path, "--out")
    assert str(info.value) == f"--out {tmp_path}: is a folder; give a file name"
    with pytest.raises(UserError) as info:
        check_writable(tmp_path / "f", "--out-dir", folder=True)
    assert str(info.value) == f"--out-dir {tmp_path}/f: not a folder"
    assert check_writable(tmp_path / "f", "--out") == tmp_path / "f"


@pytest.mark.parametrize("folder, name, checked", [
    (True, "d", "d"), (False, "d/r.csv", "d"), (True, "d/new/deeper", "d")])
def test_check_writable_tries_to_write_where_the_target_goes(tmp_path, monkeypatch,
                                                             folder, name, checked):
    """An existing folder target is tried itself; a file, or a folder yet to be made, in
    the nearest existing folder on its way."""
    from ssp.cosim import files
    (tmp_path / "d").mkdir()
    tried = []
    real = files.tempfile.TemporaryFile

    def record(dir=None):  # noqa: A002 (tempfile's own name)
        tried.append(Path(dir))
        return real(dir=dir)
    monkeypatch.setattr(files.tempfile, "TemporaryFile", record)
    files.check_writable(tmp_path / name, "--out", folder=folder)
    assert tried == [tmp_path / checked]


def test_check_writable_names_a_folder_it_cannot_write_in_and_a_read_only_file(tmp_path,
                                                                                monkeypatch):
    from ssp.cosim import files

    def refuse(dir=None):  # noqa: A002
        raise PermissionError(13, "Permission denied")
    monkeypatch.setattr(files.tempfile, "TemporaryFile", refuse)
    with pytest.raises(UserError) as info:
        files.check_writable(tmp_path / "r.csv", "--out")
    assert str(info.value) == f"--out {tmp_path}/r.csv: cannot write in {tmp_path}: " \
                              "Permission denied"
    monkeypatch.undo()
    (tmp_path / "r.csv").write_text("old")
    monkeypatch.setattr(files.os, "access", lambda path, mode: False)  # as root: pretend
    with pytest.raises(UserError) as info:
        files.check_writable(tmp_path / "r.csv", "--out")
    assert str(info.value) == f"--out {tmp_path}/r.csv: the file is not writable"


def test_a_stream_closes_its_file_once_whichever_way_it_ends(tmp_path):
    def open_files():
        return len(os.listdir("/proc/self/fd"))
    before = open_files()
    finished = CsvStream(tmp_path / "a.csv", ["a"])
    discarded = CsvStream(tmp_path / "b.csv", ["b"])
    assert open_files() == before + 2
    finished.finish()
    discarded.discard()
    assert open_files() == before
    finished.discard()  # after finish (a clean-up that runs anyway): nothing left to close
    discarded.discard()
    assert open_files() == before and (tmp_path / "a.csv").is_file()
