"""A run never deletes what it did not write (issue 28, "lost or mixed data"): every check that can fail
runs before the folder is touched; a non-empty folder without the run marker is refused; the lock is
created exclusively, never through a link, and removed at the end; files are replaced, never deleted
first; a run that ends on an error says `failed` with the reason; a full disk names the file."""
from __future__ import annotations

import errno
import json
import os

import pytest

from particle.core.cli import main
from particle.core.outdir import LOCK, MARKER
from conftest import T1

QUICK = ["--set", "solver.t_end=2e-4", "--set", "output.frames_every=20", "--set", "output.checkpoint_every=20",
         "--quiet"]


def run(out, *extra: str) -> int:
    return main(["run", str(T1), "--out", str(out), *QUICK, *extra])


def snapshot(folder) -> dict:
    """Every file under `folder` (the lock aside) with its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name != LOCK}


def one_line(capsys, *words: str) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, err
    return err


@pytest.fixture
def previous(tmp_path):
    """The folder of a complete earlier run and its files."""
    out = tmp_path / "run"
    assert run(out) == 0
    assert json.loads((out / "summary.json").read_text())["status"] == "complete"
    assert (out / "checkpoint.npz").is_file() and len(list((out / "frames").glob("*.vtu"))) > 1
    return out, snapshot(out)


def test_a_folder_of_someone_elses_data_is_refused_and_left_whole(tmp_path, capsys):
    out = tmp_path / "data"
    (out / "frames").mkdir(parents=True)
    for name in ("history.csv", "checkpoint.npz", "frames.pvd", "frames/notes.txt", "notes.txt"):
        (out / name).write_text(f"mine: {name}\n")
    before = snapshot(out)
    assert run(out) == 2
    one_line(capsys, "--out", MARKER)
    assert snapshot(out) == before and not (out / LOCK).exists()


def test_a_lock_that_is_a_link_is_refused_and_its_target_untouched(previous, tmp_path, capsys):
    out, before = previous
    target = tmp_path / "precious.txt"
    target.write_text("keep me\n")
    os.symlink(target, out / LOCK)
    assert run(out) == 2
    one_line(capsys, "lock", "symbolic link")
    assert target.read_text() == "keep me\n" and snapshot(out) == before


def test_the_lock_is_removed_at_the_end(previous):
    out, _ = previous
    assert not (out / LOCK).exists()


@pytest.mark.parametrize("bad", [
    ["--set", "solver.dt=1.0"],                                                          # above the limit
    ["--set", 'supports.end.select={edge="left", span=[0.5, 0.6]}'],                     # selects nothing
    ["--set", 'notches.n={from=[0.501, 0.1], to=[0.509, 0.1]}'],                         # cuts no bond
    ["--solver", "fem", "--set", 'notches.n={from=[0.505, 0.0], to=[0.505, 0.1]}'],      # off a mesh line
])
def test_a_set_up_error_leaves_the_previous_results_as_they_were(previous, capsys, bad):
    out, before = previous
    assert run(out, *bad) == 2
    one_line(capsys, "error:")
    assert snapshot(out) == before
    assert json.loads((out / "summary.json").read_text())["status"] == "complete"


def test_an_empty_out_is_refused_and_the_current_folder_untouched(tmp_path, monkeypatch, capsys):
    (tmp_path / "history.csv").write_text("someone's\n")
    monkeypatch.chdir(tmp_path)
    before = snapshot(tmp_path)
    assert main(["run", str(T1), "--out", "", *QUICK]) == 2
    one_line(capsys, "--out", "empty")
    assert snapshot(tmp_path) == before


def test_a_frames_link_is_refused_by_name(previous, tmp_path, capsys):
    out, _ = previous
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "frame_000000.vtu").write_text("not yours\n")
    for p in (out / "frames").iterdir():
        p.unlink()
    (out / "frames").rmdir()
    os.symlink(elsewhere, out / "frames")
    before = snapshot(out)
    assert run(out) == 2
    one_line(capsys, "'frames'", "symbolic link")
    assert snapshot(out) == before and (elsewhere / "frame_000000.vtu").read_text() == "not yours\n"


def test_a_rerun_keeps_the_previous_results_until_it_replaces_them(previous, monkeypatch):
    """During the new run the old history is still there; after it, only the new run's files remain
    (the old run's surplus frames and its checkpoint, which the new run does not write, are gone)."""
    out, before = previous
    import particle.core.driver as driver
    seen = {}
    real = driver.run_steps

    def look(*a, **k):
        seen["history"] = (out / "history.csv").read_bytes()
        seen["status"] = json.loads((out / "summary.json").read_text())["status"]
        return real(*a, **k)
    monkeypatch.setattr(driver, "run_steps", look)
    assert main(["run", str(T1), "--out", str(out), "--set", "solver.t_end=1e-4", "--set", "output.frames_every=40",
                 "--quiet"]) == 0
    assert seen == {"history": before["history.csv"], "status": "running"}
    pvd = (out / "frames.pvd").read_text()
    assert pvd.count("<DataSet") == len(list((out / "frames").glob("*.vtu")))
    assert not (out / "checkpoint.npz").exists() and (out / "history.csv").read_bytes() != before["history.csv"]


def test_a_run_ending_on_an_error_says_failed_with_the_reason(previous, monkeypatch, capsys):
    out, before = previous
    from particle.core.output import FrameWriter

    def broken(self, *a, **k):
        raise OSError(errno.EIO, "Input/output error", str(self.out / "frames" / "frame_000001.vtu"))
    monkeypatch.setattr(FrameWriter, "write", broken)
    assert run(out) == 2
    one_line(capsys, "frame_000001.vtu")
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and "frame_000001.vtu" in s["reason"]
    assert "history.csv" in s["kept_from_previous_run"]
    assert (out / "history.csv").read_bytes() == before["history.csv"]       # kept, and named as kept


def test_a_full_disk_names_the_file_and_the_summary_says_failed(tmp_path, monkeypatch, capsys):
    """fsync of every summary after the `running` one fails as on a full disk (errno only, no file name)."""
    out = tmp_path / "run"
    real, writes = os.fsync, []

    def fsync(fd):
        if ".summary.json." in os.readlink(f"/proc/self/fd/{fd}"):
            writes.append(fd)
            if len(writes) > 1:
                raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd)
    monkeypatch.setattr(os, "fsync", fsync)
    assert run(out) == 2
    one_line(capsys, str(out / "summary.json"), "No space left")
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and "No space left" in s["reason"]
