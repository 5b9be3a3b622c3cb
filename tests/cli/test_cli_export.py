"""``wfc3gwcs export``, run as a real subprocess."""

from __future__ import annotations

import subprocess
import sys

import pytest

import wfc3gwcs


def run(*args, cwd):
    return subprocess.run([sys.executable, "-m", "wfc3gwcs", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def test_export_one_solution(tmp_path):
    proc = run("export", "--filter", "F606W", "--chip", "1", "-o", "f606w_chip1.asdf",
               cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "f606w_chip1.asdf" in proc.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f606w_chip1.asdf"]
    assert wfc3gwcs.load(tmp_path / "f606w_chip1.asdf") == wfc3gwcs.bundled_solution("F606W", 1)


def test_export_default_name_and_case_insensitive_filter(tmp_path):
    proc = run("export", "--filter", "f850lp", "--chip", "2", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    loaded = wfc3gwcs.load(tmp_path / "f850lp_chip2.asdf")
    assert loaded == wfc3gwcs.bundled_solution("F850LP", 2)


def test_export_all_writes_20_solutions(tmp_path):
    out = tmp_path / "solutions"
    proc = run("export", "--all", "-o", str(out), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    names = sorted(p.name for p in out.iterdir())
    expected = sorted(f"{f.lower()}_chip{c}.asdf" for f in wfc3gwcs.FILTERS for c in (1, 2))
    assert names == expected and len(names) == 20
    for f in wfc3gwcs.FILTERS:
        for c in (1, 2):
            solution = wfc3gwcs.load(out / f"{f.lower()}_chip{c}.asdf")
            assert solution == wfc3gwcs.bundled_solution(f, c)
            assert solution.table_origin == "released"
    # a second run refuses to overwrite, and leaves the files alone ...
    before = {n: (out / n).read_bytes() for n in names}
    proc = run("export", "--all", "-o", str(out), cwd=tmp_path)
    assert proc.returncode == 2 and "--overwrite" in proc.stderr
    assert {n: (out / n).read_bytes() for n in names} == before
    # ... unless asked to
    proc = run("export", "--all", "-o", str(out), "--overwrite", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in out.iterdir()) == expected  # no temporary files left


@pytest.mark.parametrize(("args", "words"), [
    (["--filter", "F999W", "--chip", "1"], ["F999W", "F606W"]),
    (["--filter", "F606W"], ["--chip"]),
    (["--all", "--chip", "1"], ["--chip", "--all"]),
    (["--filter", "F606W", "--chip", "3"], ["invalid choice"]),
    (["--filter", "F606W", "--all"], ["not allowed"]),
])
def test_export_refuses_bad_usage(args, words, tmp_path):
    proc = run("export", *args, cwd=tmp_path)
    assert proc.returncode == 2
    for word in words:
        assert word in proc.stderr, (word, proc.stderr)
    assert list(tmp_path.iterdir()) == []


def test_export_is_listed_in_help(tmp_path):
    proc = run("--help", cwd=tmp_path)
    assert proc.returncode == 0 and "export" in proc.stdout
