"""The command line, run as a real subprocess."""

import subprocess
import sys

import numpy as np
import pytest
from astropy.table import Table
from released_reference import released_meta

import wfc3gwcs


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "wfc3gwcs", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def test_demo_prints_summary_for_every_filter():
    proc = run("demo")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    for name in wfc3gwcs.FILTERS:
        rows = [ln for ln in lines if ln.startswith(name + " ")]
        assert len(rows) == 2, name
        for row in rows:
            round_trip = float(row.split()[-1])
            assert round_trip < 1e-6
    # F606W chip 2 centre: the released routine's value (independent transcription)
    row = next(ln for ln in lines if ln.startswith("F606W ") and ln.split()[1] == "2")
    X, Y = released_meta("F606W", 2, 2048.0, 1024.0)
    assert row.split()[2:4] == [f"{X[0]:.3f}", f"{Y[0]:.3f}"]


@pytest.fixture
def star_table(tmp_path, rng):
    n = 50
    t = Table({"x": rng.uniform(0, 4095, n), "y": rng.uniform(0, 2050, n),
               "chip": rng.integers(1, 3, n)})
    return t


@pytest.mark.parametrize("suffix", [".csv", ".ecsv", ".fits"])
def test_correct_adds_meta_columns(tmp_path, star_table, suffix):
    path = tmp_path / f"stars{suffix}"
    star_table.write(path, format={".csv": "ascii.csv", ".ecsv": "ascii.ecsv"}.get(suffix))
    proc = run("correct", str(path), "--filter", "f814w", "--chip-column", "chip")
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / f"stars_meta{suffix}"
    t = Table.read(out, format={".csv": "ascii.csv", ".ecsv": "ascii.ecsv"}.get(suffix))
    for chip in (1, 2):
        sel = np.asarray(t["chip"]) == chip
        X, Y = wfc3gwcs.distortion_model("F814W", chip)(star_table["x"][sel],
                                                         star_table["y"][sel])
        np.testing.assert_allclose(t["X"][sel], X, rtol=0, atol=1e-9)
        np.testing.assert_allclose(t["Y"][sel], Y, rtol=0, atol=1e-9)


def test_correct_origin_conventions_agree(tmp_path, star_table):
    outs = {}
    for origin, shift in (("0", 0.0), ("1", 1.0), ("paper", 0.5)):
        t = star_table.copy()
        t["x"] = t["x"] + shift
        t["y"] = t["y"] + shift
        path = tmp_path / f"s{origin}.ecsv"
        t.write(path)
        proc = run("correct", str(path), "--filter", "F606W", "--chip", "1", "--origin", origin,
                   "-o", str(tmp_path / f"o{origin}.ecsv"))
        assert proc.returncode == 0, proc.stderr
        outs[origin] = Table.read(tmp_path / f"o{origin}.ecsv")
    for origin in ("1", "paper"):
        np.testing.assert_allclose(outs[origin]["X"], outs["0"]["X"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(outs[origin]["Y"], outs["0"]["Y"], rtol=0, atol=1e-9)


def test_correct_errors_are_clear(tmp_path, star_table):
    path = tmp_path / "s.ecsv"
    star_table.write(path)
    proc = run("correct", str(path), "--filter", "F999W", "--chip", "1")
    assert proc.returncode == 2 and "F999W" in proc.stderr and "F606W" in proc.stderr
    proc = run("correct", str(path), "--filter", "F606W")
    assert proc.returncode == 2 and "--chip" in proc.stderr
    proc = run("correct", str(path), "--filter", "F606W", "--chip", "1", "--x-column", "xx")
    assert proc.returncode == 2 and "'xx'" in proc.stderr
    proc = run("correct", str(tmp_path / "missing.csv"), "--filter", "F606W", "--chip", "1")
    assert proc.returncode == 2 and "no such table" in proc.stderr
    star_table["x"][3] = 5000.0
    star_table.write(path, overwrite=True)
    proc = run("correct", str(path), "--filter", "F606W", "--chip", "1")
    assert proc.returncode == 2 and "outside" in proc.stderr


def test_version():
    proc = run("--version")
    assert proc.returncode == 0 and proc.stdout.startswith("wfc3gwcs ")


def test_errors_name_the_flag_not_the_python_keyword(tmp_path):
    # a second export without --overwrite: the message names the flag
    out = tmp_path / "solutions"
    assert run("export", "--filter", "F606W", "--chip", "1", "-o", str(out),
               cwd=tmp_path).returncode == 0
    proc = run("export", "--filter", "F606W", "--chip", "1", "-o", str(out), cwd=tmp_path)
    assert proc.returncode == 2
    assert "--overwrite" in proc.stderr and "overwrite=True" not in proc.stderr


def test_exposure_options_are_declared_once_and_reach_both_builders():
    """attach and update take the same exposure options (declared once in cli/_options)
    and pass them as keywords wcs_from_exposure accepts (update_fits forwards them)."""
    import inspect

    from wfc3gwcs.cli import _options, build_parser
    from wfc3gwcs.wcs.fits import wcs_from_exposure
    from wfc3gwcs.writeback.update import update_fits

    argv = ["x.fits", "--fix-scale", "--step", "32", "--filter", "f555w", "--nearest-filter"]
    parser = build_parser()
    parsed = [_options.exposure_kwargs(parser.parse_args([command, *argv]))
              for command in ("attach", "update")]
    assert parsed[0] == parsed[1] == {"fix_scale": True, "step": 32, "filter": "f555w",
                                      "use_nearest_filter": True}
    assert set(parsed[0]) <= set(inspect.signature(wcs_from_exposure).parameters)
    # update_fits hands its other keywords to wcs_from_exposure
    kinds = {p.kind for p in inspect.signature(update_fits).parameters.values()}
    assert inspect.Parameter.VAR_KEYWORD in kinds
