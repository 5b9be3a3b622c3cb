"""The package's exceptions and warnings: one module, a common base, all at the top level."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import warnings

import pytest

import wfc3gwcs
import wfc3gwcs.errors as errors


def _package_modules():
    for info in pkgutil.walk_packages(wfc3gwcs.__path__, "wfc3gwcs."):
        if info.name.endswith("__main__"):
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield importlib.import_module(info.name)


@pytest.fixture(scope="module")
def classes():
    """Every exception or warning class defined anywhere in the package, by module."""
    found = {}
    for module in [wfc3gwcs, *_package_modules()]:
        for name, obj in vars(module).items():
            if (inspect.isclass(obj) and issubclass(obj, BaseException)
                    and obj.__module__.startswith("wfc3gwcs")):
                found.setdefault(obj, []).append(f"{module.__name__}.{name}")
    return found


def test_every_class_is_defined_in_errors_and_has_the_common_base(classes):
    assert len(classes) >= 10
    for cls, where in classes.items():
        assert cls.__module__ == "wfc3gwcs.errors", (cls, where)
        if issubclass(cls, Warning):
            assert issubclass(cls, errors.Wfc3GwcsWarning) and issubclass(cls, UserWarning)
        else:
            assert issubclass(cls, errors.Wfc3GwcsError), (cls, where)


def test_every_class_is_importable_from_the_top_level(classes):
    for cls in classes:
        assert getattr(wfc3gwcs, cls.__name__) is cls
        assert cls.__name__ in wfc3gwcs.__all__
    assert set(errors.__all__) == {cls.__name__ for cls in classes}


@pytest.mark.parametrize(("old", "name", "builtin"), [
    ("wfc3gwcs.asdf", "FileFormatError", ValueError),
    ("wfc3gwcs.asdf.files", "FileFormatError", ValueError),
    ("wfc3gwcs.solutions", "SolutionMismatchError", ValueError),
    ("wfc3gwcs.wcs.checks", "HeaderError", ValueError),
    ("wfc3gwcs.wcs.fit", "PointingFitError", ValueError),
    ("wfc3gwcs.wcs.fit", "PointingFitWarning", UserWarning),
    ("wfc3gwcs.calibration", "DegeneracyError", ValueError),
    ("wfc3gwcs.calibration", "ConvergenceWarning", UserWarning),
    ("wfc3gwcs.calibration", "SparseCellWarning", UserWarning),
])
def test_old_homes_and_builtin_bases_still_work(old, name, builtin):
    cls = getattr(importlib.import_module(old), name)
    assert cls is getattr(errors, name) and issubclass(cls, builtin)


def test_a_real_error_is_caught_by_the_base(tmp_path):
    bad = tmp_path / "bad.asdf"
    bad.write_bytes(b"#ASDF 1.0.0\nnot yaml: [\n")
    with pytest.raises(wfc3gwcs.Wfc3GwcsError, match=r"bad\.asdf"):
        wfc3gwcs.load(bad)
    with pytest.raises(wfc3gwcs.Wfc3GwcsError, match="F814W"):
        wfc3gwcs.correct([1.0], [1.0], filter="F814W", chip=1,
                         solution=wfc3gwcs.bundled_solution("F606W", 1))
