"""One atomic writer: killed writes are cleaned up, no-hard-link filesystems still work,
and ``save`` and ``wfc3gwcs attach`` both use it (with fsync)."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import textwrap

import asdf
import pytest

import wfc3gwcs
from wfc3gwcs.cli import attach
from wfc3gwcs.examples import example_table

KILLED_SAVE = textwrap.dedent("""
    import os, signal, sys
    import asdf, wfc3gwcs
    from wfc3gwcs.examples import example_table

    def dying_write_to(self, fd, **kwargs):
        fd.write(b"#ASDF 1.0.0\\n%YAML 1.1\\n--- half a file")
        fd.flush()
        os.kill(os.getpid(), getattr(signal, sys.argv[2]))

    asdf.AsdfFile.write_to = dying_write_to
    wfc3gwcs.save(example_table(1), sys.argv[1], overwrite=True)
""")


def parts(directory):
    return sorted(p.name for p in directory.iterdir() if p.name.endswith(".part"))


@pytest.mark.parametrize("sig", ["SIGKILL", "SIGTERM"])
def test_killed_save_leaves_a_part_file_the_next_save_removes(tmp_path, sig):
    target = tmp_path / "t.asdf"
    run = subprocess.run([sys.executable, "-c", KILLED_SAVE, str(target), sig],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == -getattr(signal, sig), run.stderr
    assert len(parts(tmp_path)) == 1 and not target.exists()  # the killed writer's temp
    wfc3gwcs.save(example_table(2), target)
    assert parts(tmp_path) == []
    assert wfc3gwcs.load(target).grid == example_table(2).grid


def test_stale_part_cleanup_is_logged_and_spares_live_writers(tmp_path, caplog):
    target = tmp_path / "t.asdf"
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".t.asdf.pid{dead.pid}.abc123.part"
    live = tmp_path / f".t.asdf.pid{os.getppid()}.def456.part"  # a running process
    other = tmp_path / f".u.asdf.pid{dead.pid}.abc123.part"  # another target's
    for p in (stale, live, other):
        p.write_bytes(b"partial")
    with caplog.at_level("WARNING", logger="wfc3gwcs"):
        wfc3gwcs.save(example_table(1), target)
    assert not stale.exists() and live.exists() and other.exists()
    assert "interrupted write" in caplog.text and stale.name in caplog.text


def _no_hard_links(src, dst, *args, **kwargs):
    raise OSError(errno.EPERM, "Operation not permitted (no hard links here)", str(dst))


def test_save_without_hard_links_falls_back_and_still_never_clobbers(tmp_path, monkeypatch):
    monkeypatch.setattr(os, "link", _no_hard_links)
    target = wfc3gwcs.save(example_table(1), tmp_path / "t.asdf")
    assert wfc3gwcs.load(target).grid == example_table(1).grid
    before = target.read_bytes()
    with pytest.raises(FileExistsError, match="overwrite"):
        wfc3gwcs.save(example_table(2), target)
    assert target.read_bytes() == before
    assert parts(tmp_path) == []


def test_fallback_reservation_is_exclusive(tmp_path, monkeypatch):
    """The name is reserved with O_EXCL: a file that appears during the write survives."""
    from wfc3gwcs import _atomic

    monkeypatch.setattr(os, "link", _no_hard_links)
    target = tmp_path / "t.asdf"

    def write(stream):
        stream.write(b"ours")
        target.write_bytes(b"theirs")  # another writer got there first

    with pytest.raises(FileExistsError, match="--overwrite"):
        _atomic.atomic_write(target, write, hint="pass --overwrite")
    assert target.read_bytes() == b"theirs"
    assert parts(tmp_path) == []


def test_writes_fsync_the_file_and_the_directory(tmp_path, monkeypatch):
    synced = []
    real = os.fsync

    def spy(fd):
        synced.append(os.path.isdir(f"/proc/self/fd/{fd}") if os.path.exists("/proc/self/fd")
                      else None)
        return real(fd)

    monkeypatch.setattr(os, "fsync", spy)
    wfc3gwcs.save(example_table(1), tmp_path / "t.asdf")
    attach.write_tree({"x": 1}, tmp_path / "a.asdf")
    if os.path.exists("/proc/self/fd"):
        assert synced == [False, True, False, True]  # file then directory, both writers
    else:
        assert len(synced) == 4


def test_attach_uses_the_one_writer(tmp_path, monkeypatch):
    from wfc3gwcs import _atomic

    calls = []
    real = _atomic.atomic_write

    def spy(*args, **kwargs):
        calls.append(kwargs.get("hint"))
        return real(*args, **kwargs)

    monkeypatch.setattr(_atomic, "atomic_write", spy)
    monkeypatch.setattr(attach, "atomic_write", spy, raising=False)
    path = attach.write_tree({"x": 1}, tmp_path / "a.asdf")
    with asdf.open(path) as af:
        assert af.tree["x"] == 1
    with pytest.raises(FileExistsError, match="pass --overwrite"):
        attach.write_tree({"x": 2}, path)
    assert calls == ["pass --overwrite", "pass --overwrite"]
