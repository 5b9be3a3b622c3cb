"""The bundled solutions: the released routine's numbers (default) and the transcription of
Tables A and 3 (``source="paper"``), provenance, name checks."""

from importlib import resources

import numpy as np
import pytest
import yaml

import wfc3gwcs
from wfc3gwcs.solution import bundled_solution, normalize_chip, normalize_filter

PAPER_FILTERS = ("F225W", "F275W", "F336W", "F390W", "F438W", "F555W", "F606W", "F775W",
                 "F814W", "F850LP")


def test_filters_are_the_papers_ten():
    assert wfc3gwcs.FILTERS == PAPER_FILTERS


def test_table2_f606w_values_where_tables_agree():
    # Table 2 of the paper (F606W), terms w = 1..9, for the columns that match Table A.
    s1, s2 = paper("F606W", 1), paper("F606W", 2)
    assert s1.a == (0, 0, 12.044, -6.222, 0.065, 0.183, -0.054, 0.033, 0.023)
    assert s1.b[:8] == (129.384, 1.868, 0.622, 5.526, -3.211, 0.026, 0.080, -0.034)
    assert s2.a[:2] + s2.a[3:] == (0, 0, -6.069, 0.001, 0.096, 0.037, 0.076, 0.036)
    assert s2.b[:6] + s2.b[7:] == (140.280, -4.251, 0.762, 5.462, -3.063, 0.156, -0.020, 0.049)


def test_table_a_is_used_where_table2_disagrees_and_it_is_recorded():
    s1, s2 = paper("F606W", 1), paper("F606W", 2)
    assert (s1.b[8], s2.a[2], s2.b[6]) == (0.009, 11.959, 0.009)
    data = yaml.safe_load(resources.files("wfc3gwcs").joinpath("data/bellini2011.yaml")
                          .read_text())
    entries = data["polynomial"]["table2_discrepancies"]["entries"]
    found = {(e["chip"], e["coefficient"]): (e["table_A"], e["table_2"]) for e in entries}
    assert found == {(1, "b_9"): (0.009, -0.009), (2, "a_3"): (11.959, 11.960),
                     (2, "b_7"): (0.009, -0.009)}


def test_table_a_spot_values_other_filters():
    assert paper("F225W", 1).b[0] == 129.230
    assert paper("F336W", 2).a[5] == -0.151
    assert paper("F850LP", 2).a[3] == -5.985
    assert paper("F775W", 1).a[8] == 0.075


def test_table3_rows():
    lin = paper("F606W", 2).linear
    assert (lin.dx, lin.dy, lin.A, lin.B, lin.C, lin.D) == (-2.020, 2073.410, -12.035, -2.367,
                                                          2.363, -12.031)
    assert (lin.scale, lin.DX, lin.DY) == (0.999997, 0.0, 0.0)
    f775 = paper("F775W", 1).linear
    assert (f775.scale, f775.DX, f775.DY) == (1.000004, 0.260, -1.470)


def paper(filter, chip):
    return bundled_solution(filter, chip, source="paper")


def test_released_polynomials_round_to_table_a(filter_chip):
    released, printed = bundled_solution(*filter_chip), paper(*filter_chip)
    for r, p in zip(released.a + released.b, printed.a + printed.b, strict=True):
        assert abs(r - p) <= 0.0005 + 1e-12  # Table A is the 3-decimal rounding


def test_released_dy_differs_from_table_3_for_eight_filters():
    differ = [f for f in wfc3gwcs.FILTERS
              if bundled_solution(f, 1).linear.DY != paper(f, 1).linear.DY]
    assert differ == ["F225W", "F336W", "F390W", "F438W", "F555W", "F775W", "F814W",
                      "F850LP"]
    assert (bundled_solution("F555W", 2).linear.DY, paper("F555W", 2).linear.DY) == (
        -0.685, -0.535)
    for f in wfc3gwcs.FILTERS:  # everything else agrees
        r, p = bundled_solution(f, 2).linear, paper(f, 2).linear
        assert (r.dx, r.dy, r.A, r.B, r.C, r.D, r.scale, r.DX) == (
            p.dx, p.dy, p.A, p.B, p.C, p.D, p.scale, p.DX)


def test_every_solution_degenerate_terms_are_zero(filter_chip):
    for sol in (bundled_solution(*filter_chip), paper(*filter_chip)):
        # a_1 = a_2 = 0 (the x-correction's linear terms are degenerate).
        assert sol.a[:2] == (0.0, 0.0)
        assert sol.provenance["bibcode"] == "2011PASP..123..622B"
    released = bundled_solution(*filter_chip)
    assert released.table_origin == "released"
    # values at 0.001 px, rms 0.015-0.038 px, max 0.08-0.21 px (issue 10)
    both = np.concatenate([released.table_x.ravel(), released.table_y.ravel()])
    assert np.abs(np.round(both * 1000) - both * 1000).max() < 1e-6
    assert 0.01 < np.sqrt(np.mean(both**2)) < 0.04 and 0.07 < np.abs(both).max() < 0.22
    printed = paper(*filter_chip)
    assert printed.table_origin == "zero"
    assert not printed.table_x.any() and not printed.table_y.any()


def test_repr_is_short():
    text = repr(bundled_solution("F606W", 1))
    assert len(text) < 150 and "F606W chip 1" in text and "released" in text


def test_filter_names_are_case_insensitive():
    assert normalize_filter("f606w") == "F606W"
    assert normalize_filter(" F850lp ") == "F850LP"


@pytest.mark.parametrize("bad", ["F606", "F110W", "", 606])
def test_unknown_filter_names_value_and_valid_ones(bad):
    with pytest.raises(ValueError) as err:
        normalize_filter(bad)
    assert repr(bad) in str(err.value)
    assert "F606W" in str(err.value) and "F850LP" in str(err.value)


@pytest.mark.parametrize("bad", [0, 3, "1", 1.0, True, None])
def test_bad_chip_names_value(bad):
    with pytest.raises(ValueError, match="chip must be 1"):
        normalize_chip(bad)


def test_solution_rejects_bad_tables():
    sol = bundled_solution("F606W", 1)
    with pytest.raises(ValueError, match="shape"):
        sol.replace(table_x=np.zeros((18, 37)))
    bad = np.zeros((18, 38))
    bad[3, 4] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        sol.replace(table_y=bad)
    with pytest.raises(ValueError, match="table_origin"):
        sol.replace(table_origin="guessed")
    with pytest.raises(ValueError, match="9 finite"):
        sol.replace(a=sol.a[:8])


def test_solution_tables_are_read_only_and_equality():
    sol = bundled_solution("F606W", 1)
    with pytest.raises(ValueError):
        sol.table_x[0, 0] = 1.0
    assert sol == bundled_solution("f606w", 1)
    table = np.zeros((18, 38))
    table[0, 0] = 0.01
    assert sol.replace(table_x=table) != sol


@pytest.mark.parametrize("source", ["released", "paper"])
def test_bundled_solution_is_built_once_and_each_caller_owns_its_copy(source):
    """bundled_solution reads the data once (a cache) but hands out separate objects: an
    edit of one caller's provenance, or an attempt to write its tables, never reaches the
    next caller, and the numbers equal a solution built from the data files afresh."""
    from wfc3gwcs import solution as solution_module

    first = bundled_solution("f814w", 2, source=source)
    second = bundled_solution("F814W", 2, source=source)
    assert first is not second and first == second
    built = (solution_module._released_solution if source == "released"
             else solution_module._paper_solution)("F814W", 2)
    assert first == built and first.provenance == built.provenance
    first.provenance["source"] = "edited by a caller"
    first.provenance.setdefault("notes", []).append("x")
    with pytest.raises(ValueError):
        first.table_x.flags.writeable = True
    with pytest.raises(ValueError):
        first.table_y[0, 0] = 1.0
    third = bundled_solution("F814W", 2, source=source)
    assert third.provenance == built.provenance
    assert third == built
