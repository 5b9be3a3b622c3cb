"""``solution=`` from every source: a Solution, a mapping by chip, a calibration result and
any file :func:`wfc3gwcs.save` wrote (portable or not), all resolved by
:mod:`wfc3gwcs.solutions`."""

from __future__ import annotations

import asdf
import numpy as np
import pytest

import wfc3gwcs
from wfc3gwcs.asdf.files import FileFormatError
from wfc3gwcs.asdf.portable import PORTABLE_KEY
from wfc3gwcs.examples import example_solution_with_tables
from wfc3gwcs.solutions import SolutionMismatchError, solution_for, solutions_by_chip
from wfc3gwcs.wcs import bundled_exposure_path


@pytest.fixture(scope="module")
def fitted():
    """Both chips of F606W with synthetic (fitted) tables: not a bundled solution."""
    return {c: example_solution_with_tables("F606W", c, seed=c) for c in (1, 2)}


@pytest.mark.parametrize("portable", [False, True])
@pytest.mark.parametrize("chip", [1, 2])
def test_a_saved_solution_loads_back_equal(tmp_path, fitted, chip, portable):
    solution = fitted[chip]
    path = wfc3gwcs.save(solution, tmp_path / "s.asdf", portable=portable)
    back = wfc3gwcs.load(path)
    assert isinstance(back, wfc3gwcs.Solution)
    assert back == solution and back.digest() == solution.digest()
    assert back.provenance == solution.provenance
    assert back.table_origin == "fitted"
    # bit-identical chains, both directions
    x, y = np.meshgrid(np.linspace(-0.5, 4095.5, 37), np.linspace(-0.5, 2050.5, 19))
    mine, theirs = wfc3gwcs.solution_model(back), wfc3gwcs.solution_model(solution)
    for a, b in zip(mine(x, y), theirs(x, y), strict=True):
        np.testing.assert_array_equal(a, b)
    X, Y = theirs(x, y)
    for a, b in zip(mine.inverse(X, Y), theirs.inverse(X, Y), strict=True):
        np.testing.assert_array_equal(a, b)


def test_every_bundled_solution_comes_back_from_a_portable_file(tmp_path):
    for name in ("F225W", "F814W"):
        for chip in (1, 2):
            solution = wfc3gwcs.bundled_solution(name, chip)
            path = wfc3gwcs.save(solution, tmp_path / f"{name}{chip}.asdf", portable=True)
            assert wfc3gwcs.load(path) == solution
    paper = wfc3gwcs.bundled_solution("F606W", 1, source="paper")
    path = wfc3gwcs.save(paper, tmp_path / "paper.asdf", portable=True)
    back = wfc3gwcs.load(path)
    assert back == paper and back.table_origin == "zero"


def test_a_portable_file_whose_numbers_are_not_its_chain_is_refused(tmp_path, fitted):
    path = wfc3gwcs.save(fitted[1], tmp_path / "s.asdf", portable=True)
    with asdf.open(path) as af:
        tree = {k: v for k, v in af.tree.items() if k != "asdf_library"}
        tree[PORTABLE_KEY]["solution"]["polynomial"]["a"][0] += 1e-3
        asdf.AsdfFile(tree).write_to(tmp_path / "edited.asdf")
    with pytest.raises(FileFormatError, match=r"edited\.asdf.*disagrees with the solution"):
        wfc3gwcs.load(tmp_path / "edited.asdf")


@pytest.mark.parametrize("portable", [False, True])
def test_solutions_by_chip_reads_any_saved_solution_file(tmp_path, fitted, portable):
    paths = [wfc3gwcs.save(fitted[c], tmp_path / f"chip{c}.asdf", portable=portable)
             for c in (1, 2)]
    assert solutions_by_chip(paths) == fitted
    assert solutions_by_chip(paths[1]) == {2: fitted[2]}
    assert solutions_by_chip({1: paths[0], 2: fitted[2]}) == fitted
    assert solution_for(str(paths[0]), "f606w", 1) == fitted[1]
    with pytest.raises(SolutionMismatchError, match=r"filter F814W.*F606W"):
        solution_for(paths[0], "F814W", 1)


def test_a_file_without_a_solution_is_refused_naming_what_it_holds(tmp_path):
    path = wfc3gwcs.save(wfc3gwcs.distortion_model("F606W", 1), tmp_path / "m.asdf",
                         portable=True)
    with pytest.raises(TypeError, match=r"m\.asdf holds a .*(Chain|Model)"):
        solutions_by_chip(path)


def _sky(exposure):
    out = {}
    for label, wcs in exposure.wcs.items():
        ny, nx = wcs.pixel_shape[::-1]
        x, y = np.meshgrid(np.linspace(0, nx - 1, 21), np.linspace(0, ny - 1, 11))
        out[label] = wcs(x, y)
    return out


@pytest.mark.parametrize("portable", [False, True])
def test_wcs_from_exposure_with_a_solution_file_equals_with_the_solution(tmp_path, fitted,
                                                                         portable):
    path = wfc3gwcs.save(fitted[1], tmp_path / "sol.asdf", portable=portable)
    both = wfc3gwcs.save(fitted[2], tmp_path / "sol2.asdf", portable=portable)
    exposure = bundled_exposure_path()
    with_objects = wfc3gwcs.wcs_from_exposure(exposure, solution=fitted)
    with_files = wfc3gwcs.wcs_from_exposure(exposure, solution=[path, both])
    assert set(with_files.wcs) == set(with_objects.wcs)
    assert with_files.fit.pointing == with_objects.fit.pointing
    sky_files, sky_objects = _sky(with_files), _sky(with_objects)
    for label in with_objects.wcs:
        for a, b in zip(sky_files[label], sky_objects[label], strict=True):
            np.testing.assert_array_equal(a, b)
        mine = with_files.wcs[label].wfc3gwcs_meta["solution"]
        theirs = with_objects.wcs[label].wfc3gwcs_meta["solution"]
        assert mine == theirs and mine["origin"] == "fitted"
    # and differs from the bundled solution's (the tables are used)
    bundled = _sky(wfc3gwcs.wcs_from_exposure(exposure))
    label = next(iter(bundled))
    assert not np.array_equal(bundled[label][0], sky_files[label][0])


def test_cli_plot_reads_a_portable_solution(tmp_path, fitted):
    from wfc3gwcs.cli.plot import load_solutions

    path = wfc3gwcs.save(fitted[2], tmp_path / "s.asdf", portable=True)
    assert load_solutions([path], "F606W") == {2: fitted[2]}
    with pytest.raises(ValueError, match="pass --filter F606W"):
        load_solutions([path], "F814W")


def test_self_calibrate_initial_takes_a_solution_file(tmp_path):
    from wfc3gwcs.calibration.selfcal.inputs import initial_solutions
    from wfc3gwcs.calibration.simulate import SimulationConfig, simulate

    solution = wfc3gwcs.bundled_solution("F606W", 1)
    path = wfc3gwcs.save(solution, tmp_path / "s.asdf", portable=True)
    assert initial_solutions(solutions_by_chip(path), "F606W", [1]) == {1: solution}
    # self_calibrate reads the file (its filter, F814W, is checked against the catalogs')
    wrong = wfc3gwcs.save(wfc3gwcs.bundled_solution("F814W", 1), tmp_path / "w.asdf",
                          portable=True)
    catalogs = simulate(SimulationConfig.small(n_stars=600)).catalogs
    with pytest.raises(ValueError, match="mix filters"):
        wfc3gwcs.self_calibrate(catalogs, initial=wrong)
