"""Writes that respect what the path is: links written through, devices and pipes written
straight, unique temporaries, the file named in every error, nothing half-written."""

from __future__ import annotations

import os
import stat
import threading
from pathlib import Path

import numpy as np
import pytest

from intentsim.diagrams.commands import cli
from intentsim.diagrams.commands.output_paths import check_output_dir, check_output_file
from intentsim.systems.shared.output_files import (
    OutputFileError,
    default_file_mode,
    open_output,
    write_npz,
    write_text,
)


def test_a_new_file_gets_opens_mode_and_no_temporary_is_left(tmp_path):
    path = write_text(tmp_path / "a.json", "{}")
    assert path.read_text() == "{}"
    assert stat.S_IMODE(path.stat().st_mode) == default_file_mode()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]


def test_a_replaced_file_keeps_its_mode(tmp_path):
    path = tmp_path / "a.txt"
    path.write_text("old")
    path.chmod(0o640)
    write_text(path, "new")
    assert path.read_text() == "new" and stat.S_IMODE(path.stat().st_mode) == 0o640


def test_a_symlink_is_written_through(tmp_path):
    real, link = tmp_path / "real.csv", tmp_path / "link.csv"
    real.write_text("old")
    link.symlink_to(real.name)
    write_text(link, "new")
    assert link.is_symlink() and real.read_text() == "new"
    dangling = tmp_path / "dangling.npz"
    dangling.symlink_to("made.npz")
    write_npz(dangling, {"x": np.arange(3)})
    assert dangling.is_symlink() and (tmp_path / "made.npz").is_file()
    assert np.load(tmp_path / "made.npz")["x"].tolist() == [0, 1, 2]


def test_a_fifo_is_written_straight_not_replaced(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()))
    reader.start()
    write_text(fifo, "through the pipe")
    reader.join(timeout=10)
    assert got == ["through the pipe"]
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)  # still the pipe, not a regular file


@pytest.mark.skipif(not (os.path.exists("/dev/full")
                         and stat.S_ISCHR(os.stat("/dev/full").st_mode)),
                    reason="needs the /dev/full character device")
def test_a_full_device_is_an_error_naming_it_and_stays_a_device():
    with pytest.raises(OutputFileError, match=r"/dev/full: cannot write \(No space left"):
        write_text("/dev/full", "x" * 100_000)
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)


@pytest.mark.skipif(not (os.path.exists("/dev/full")
                         and stat.S_ISCHR(os.stat("/dev/full").st_mode)),
                    reason="needs the /dev/full character device")
def test_a_command_writing_to_a_full_device_says_which_file(tmp_path, capsys):
    from intentsim.diagrams.prosthesis.dataset import generate_prosthesis_dataset

    generate_prosthesis_dataset(num_subjects=1, reaches_per_subject=2, seed=0).save(
        tmp_path / "d.npz")
    code = cli.main(["evaluate", "prosthesis", "--estimator", "nearest", "--no-baselines",
                     "--jobs", "1", "--dataset", str(tmp_path / "d.npz"), "--json",
                     "/dev/full"])
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert code == 2 and last == "intentsim: error: /dev/full: cannot write (No space left on " \
                                 "device)"
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "a.txt"
    path.write_text("good")
    with pytest.raises(RuntimeError):
        with open_output(path) as f:
            f.write("half")
            raise RuntimeError("the work failed")
    assert path.read_text() == "good"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]


def test_an_unwritable_target_names_the_file(tmp_path):
    with pytest.raises(OutputFileError, match="nowhere/a.txt: cannot write"):
        write_text(tmp_path / "nowhere" / "a.txt", "x")
    with pytest.raises(OutputFileError, match="is a directory"):
        write_text(tmp_path, "x")


def test_concurrent_writers_of_one_name_never_share_a_temporary(tmp_path):
    path, errors = tmp_path / "shared.npz", []

    def write(k):
        try:
            for _ in range(5):
                write_npz(path, {"k": np.full(20_000, k)})
        except Exception as e:  # pragma: no cover - the failure this test looks for
            errors.append(e)

    threads = [threading.Thread(target=write, args=(k,)) for k in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    k = np.load(path)["k"]
    assert k[0] in (0, 1, 2) and np.all(k == k[0])  # one writer's whole file
    assert [p.name for p in tmp_path.iterdir()] == ["shared.npz"]


def test_read_only_folders_are_refused_before_any_work(tmp_path, monkeypatch):
    real_access = os.access

    def access(path, mode):  # a read-only file system: what os.access reports even to root
        return False if Path(path) == tmp_path and mode & os.W_OK else real_access(path, mode)

    monkeypatch.setattr(os, "access", access)
    with pytest.raises(ValueError, match="--json .*read-only"):
        check_output_file(tmp_path / "new" / "r.json", "--json")
    with pytest.raises(ValueError, match="--figures .*read-only"):
        check_output_dir(tmp_path / "figs", "--figures")


def test_the_cli_names_the_file_of_an_os_error(capsys, monkeypatch):
    def run(args):
        raise OSError(28, "No space left on device")  # no file: the CLI says so plainly
    monkeypatch.setattr(cli, "build_parser", lambda argv: _Stub(run))
    assert cli.main(["x"]) == 2
    assert capsys.readouterr().err.strip() == "intentsim: error: [Errno 28] No space left on device"

    def run_named(args):
        raise FileNotFoundError(2, "No such file or directory", "/data/a.csv")
    monkeypatch.setattr(cli, "build_parser", lambda argv: _Stub(run_named))
    assert cli.main(["x"]) == 2
    assert "/data/a.csv" in capsys.readouterr().err


class _Stub:
    def __init__(self, run):
        self._run = run

    def parse_args(self, argv):
        return self

    def __getattr__(self, name):
        raise AttributeError(name)
