"""The documentation builds with ``sphinx-build -W`` and the tutorials are wired in."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[2] / "docs"
TUTORIALS = ("attach_wcs", "two_epoch_astrometry", "asdf_sharing", "resampling")


@pytest.mark.docs
def test_sphinx_build_is_warning_free(tmp_path):
    """Full HTML build, warnings are errors; notebooks are not executed here (nbmake runs
    them as tests), but the concepts figures are drawn from the package."""
    out = tmp_path / "html"
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-b", "html", "-q",
         "-D", "nb_execution_mode=off", "-d", str(tmp_path / "doctrees"), str(DOCS),
         str(out)],
        capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    for page in ("index", "concepts", "conventions", "api", "tutorials/index",
                 *(f"tutorials/{t}" for t in TUTORIALS)):
        assert (out / f"{page}.html").is_file(), page
    # Every markdown page in docs/ (others' pages included) made it into the build.
    for md in DOCS.glob("*.md"):
        assert (out / f"{md.stem}.html").is_file(), md.name
    concepts = (out / "concepts.html").read_text()
    for fig in ("distortion_correction", "distortion_nonlinear", "lookup_table_geometry",
                "pixel_area_map", "pointing_residuals"):
        assert f"_images/{fig}.png" in concepts
        assert (out / "_images" / f"{fig}.png").stat().st_size > 10_000
    api = (out / "api.html").read_text()
    for name in ("wfc3gwcs.distortion_model", "wfc3gwcs.build_wcs",
                 "wfc3gwcs.astrometry.align", "wfc3gwcs.astrometry.pixel_area_map",
                 "wfc3gwcs.plotting.plot_distortion", "wfc3gwcs.save"):
        assert f'id="{name}"' in api, name


def test_tutorials_are_clean_notebooks_in_the_toctree():
    index = (DOCS / "tutorials" / "index.md").read_text()
    for name in TUTORIALS:
        assert name in index
        nb = json.loads((DOCS / "tutorials" / f"{name}.ipynb").read_text())
        code = [c for c in nb["cells"] if c["cell_type"] == "code"]
        assert code, name
        # stored without outputs: they are executed by nbmake and by the docs build
        assert all(not c.get("outputs") for c in code), name
        assert nb["metadata"]["kernelspec"]["name"] == "python3"


def test_pytest_config_runs_the_notebooks():
    import tomllib

    config = tomllib.loads((DOCS.parent / "pyproject.toml").read_text())
    ini = config["tool"]["pytest"]["ini_options"]
    assert "tests" in ini["testpaths"] and "docs/tutorials" in ini["testpaths"]
    assert "--nbmake" in ini["addopts"]
    test_extra = " ".join(config["project"]["optional-dependencies"]["test"])
    for package in ("nbmake", "ipykernel", "matplotlib", "sphinx", "myst-nb", "numpydoc",
                    "furo"):
        assert package in test_extra, package


def test_api_page_covers_the_public_api():
    import wfc3gwcs

    api = (DOCS / "api.md").read_text()
    missing = [n for n in wfc3gwcs.__all__ if n != "__version__" and f"wfc3gwcs.{n}" not in api]
    assert not missing, f"public names not in docs/api.md: {missing}"


def test_docs_marker_selects_the_build_and_the_notebooks():
    """``-m docs`` picks exactly the docs build and the three notebooks, ``-m "not docs"``
    none of them: the two steps of ``.ci/run`` together run what ``python -m pytest`` runs."""
    def collect(expr: str) -> set[str]:
        proc = subprocess.run(
            [sys.executable, "-m", "pytest", "--collect-only", "-q", "-m", expr, "-p",
             "no:cacheprovider", "tests/project/test_docs.py", "docs/tutorials"],
            capture_output=True, text=True, timeout=300, cwd=DOCS.parent)
        assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
        return {line for line in proc.stdout.splitlines() if "::" in line or ".ipynb" in line}

    docs, rest = collect("docs"), collect("not docs")
    assert docs == {"tests/project/test_docs.py::test_sphinx_build_is_warning_free",
                    *(f"docs/tutorials/{t}.ipynb::{t}.ipynb" for t in TUTORIALS)}, docs
    assert rest and not rest & docs
    assert "tests/project/test_docs.py::test_api_page_covers_the_public_api" in rest
    ci = (DOCS.parent / ".ci" / "run").read_text()
    assert 'python -m pytest -m "not docs"' in ci and "python -m pytest -m docs" in ci
