"""The built distributions: a wheel and an sdist made from this tree with ``python -m build``.

The wheel must ship the schemas inside the package (``wfc3gwcs/asdf/schemas``, from the
top-level ``schemas/`` folder, the only copy), the bundled data and the licence, and must
serve its schemas when imported from an unpacked copy; the sdist must carry everything its
own tests need. The build runs once per module, without build isolation (``setuptools`` and
``build`` are test dependencies), into a temporary directory.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
#: Folders of the tree whose every file the sdist must carry (the tests' own inputs).
SDIST_FOLDERS = ("schemas", "tests", "docs", ".ci")
SKIPPED_PARTS = {"__pycache__", "_build", ".ipynb_checkpoints", ".pytest_cache", ".hypothesis"}


def tree_files(folder: str) -> list[Path]:
    """Files below ``REPO/folder`` (relative to REPO), without caches and build outputs."""
    return sorted(p.relative_to(REPO) for p in (REPO / folder).rglob("*")
                  if p.is_file() and not SKIPPED_PARTS & set(p.parts) and p.suffix != ".pyc")


@pytest.fixture(scope="module")
def dists(tmp_path_factory) -> dict[str, Path]:
    if not (REPO / "pyproject.toml").is_file():
        pytest.fail(f"the packaging tests run from a source tree (no pyproject.toml in {REPO})")
    out = tmp_path_factory.mktemp("dist")
    proc = subprocess.run([sys.executable, "-m", "build", "--no-isolation", "--outdir",
                           str(out), str(REPO)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    (wheel,) = out.glob("wfc3gwcs-*.whl")
    (sdist,) = out.glob("wfc3gwcs-*.tar.gz")
    return {"wheel": wheel, "sdist": sdist}


def test_source_tree_has_no_symbolic_links():
    """A checkout without symbolic links (Windows) must be complete."""
    for folder in ("wfc3gwcs", "schemas", "tests", "docs"):
        links = [p for p in (REPO / folder).rglob("*") if p.is_symlink()]
        assert not links, links
    assert not (REPO / "wfc3gwcs" / "asdf" / "schemas").exists()


def test_wheel_ships_schemas_data_and_licence(dists):
    with zipfile.ZipFile(dists["wheel"]) as whl:
        names = set(whl.namelist())
        schemas = tree_files("schemas")
        assert len(schemas) >= 4 and any(p.parts[1] == "manifests" for p in schemas)
        for rel in schemas:
            packaged = Path("wfc3gwcs", "asdf", *rel.parts).as_posix()
            assert packaged in names, packaged
            assert whl.read(packaged) == (REPO / rel).read_bytes(), packaged
        for data in ("wfc3gwcs/wcs/data/2chipC.fits.gz", "wfc3gwcs/data/bellini2011.yaml"):
            assert data in names, data
        modules = sorted(p.relative_to(REPO).as_posix()
                         for p in (REPO / "wfc3gwcs").rglob("*.py")
                         if "__pycache__" not in p.parts)
        assert set(modules) <= names, set(modules) - names
        (dist_info,) = {n.split("/")[0] for n in names if ".dist-info/" in n}
        assert whl.read(f"{dist_info}/licenses/LICENSE") == (REPO / "LICENSE").read_bytes()
        metadata = whl.read(f"{dist_info}/METADATA").decode()
    assert "License-Expression: BSD-3-Clause" in metadata.splitlines()
    assert "License-File: LICENSE" in metadata.splitlines()
    # the package and nothing else: no top-level schemas/, tests/ or docs/
    assert {n.split("/")[0] for n in names} == {"wfc3gwcs", dist_info}


def test_unpacked_wheel_serves_its_own_schemas(dists, tmp_path):
    """Imported from the unpacked wheel (first on the path), the extension finds the schemas
    inside that copy with importlib.resources, asdf serves every schema and the manifest
    from there, and a solution round-trips through a file."""
    site = tmp_path / "site"
    with zipfile.ZipFile(dists["wheel"]) as whl:
        whl.extractall(site)
    script = r'''
import json, sys
import asdf
import wfc3gwcs
from wfc3gwcs.asdf import extension as ext
sol = wfc3gwcs.bundled_solution("F606W", 1)
path = wfc3gwcs.save(sol, sys.argv[1])
served = asdf.get_config().resource_manager
schemas = {name: served[ext.SCHEMA_URI_PREFIX + name].decode() for name in sys.argv[2:]}
print(json.dumps({"package": wfc3gwcs.__file__, "root": str(ext.schemas_root()),
                  "manifest": served[ext.MANIFEST_URI].decode(), "schemas": schemas,
                  "same": wfc3gwcs.load(path) == sol}))
'''
    env = dict(os.environ, PYTHONPATH=str(site))
    schemas = [p for p in tree_files("schemas") if "manifests" not in p.parts]
    proc = subprocess.run([sys.executable, "-c", script, str(tmp_path / "s.asdf"),
                           *(p.stem for p in schemas)],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert Path(out["package"]).is_relative_to(site)
    assert Path(out["root"]) == site / "wfc3gwcs" / "asdf" / "schemas"
    manifest = REPO / "schemas" / "manifests" / "wfc3gwcs-1.1.0.yaml"
    assert out["manifest"] == manifest.read_text()
    assert out["schemas"] == {p.stem: (REPO / p).read_text() for p in schemas}
    assert out["same"] is True


def test_sdist_carries_what_its_tests_need(dists):
    with tarfile.open(dists["sdist"]) as sdist:
        names = {n.split("/", 1)[1] for n in sdist.getnames() if "/" in n}
    for name in ("LICENSE", "README.md", "pyproject.toml", "setup.py", "MANIFEST.in",
                 "tests/conftest.py", "wfc3gwcs/wcs/data/2chipC.fits.gz"):
        assert name in names, name
    for folder in SDIST_FOLDERS:
        files = tree_files(folder)
        assert files, folder
        missing = [p.as_posix() for p in files if p.as_posix() not in names]
        assert not missing, missing


def test_minimum_constraints_pin_the_declared_lower_bounds():
    """.ci/minimum-constraints.txt pins each core dependency at exactly the lower bound
    pyproject.toml declares, so the minimum-versions step of .ci/run tests what is
    promised."""
    import tomllib

    from packaging.requirements import Requirement

    config = tomllib.loads((REPO / "pyproject.toml").read_text())
    declared = {}
    for line in config["project"]["dependencies"]:
        req = Requirement(line)
        (spec,) = req.specifier  # one lower bound each
        assert spec.operator == ">=", line
        declared[req.name.lower()] = spec.version
    pinned = {}
    for line in (REPO / ".ci" / "minimum-constraints.txt").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            req = Requirement(line)
            (spec,) = req.specifier
            assert spec.operator == "==", line
            pinned[req.name.lower()] = spec.version
    assert pinned == declared
    assert "-c .ci/minimum-constraints.txt" in (REPO / ".ci" / "run").read_text()
