"""Every module that logs does so through ``logging.getLogger(__name__)``.

So a user filters by the module path (``wfc3gwcs.pointing.fit``) or any parent
(``wfc3gwcs.pointing``, ``wfc3gwcs``) with the standard logging configuration.
"""

from __future__ import annotations

import importlib
import logging
import pkgutil

import wfc3gwcs

#: Modules of the lead's issue-10 rewrite that still name their logger by hand (issue 14,
#: item 6); they are checked to log under the package at least.
PENDING: set[str] = set()  # modules not yet logging under their own name


def module_loggers() -> dict[str, list[logging.Logger]]:
    found = {}
    for info in pkgutil.walk_packages(wfc3gwcs.__path__, prefix="wfc3gwcs."):
        if info.name.endswith(".__main__"):  # runs the command line on import
            continue
        module = importlib.import_module(info.name)
        loggers = [v for v in vars(module).values() if isinstance(v, logging.Logger)]
        if loggers:
            found[info.name] = loggers
    return found


def test_modules_log_under_their_own_name():
    found = module_loggers()
    assert {"wfc3gwcs.pointing.fit", "wfc3gwcs.wcs.fits"} <= set(found)
    for name, loggers in found.items():
        for logger in loggers:
            if name in PENDING:
                assert logger.name.startswith("wfc3gwcs."), (name, logger.name)
            else:
                assert logger.name == name, (name, logger.name)


def test_the_pointing_fit_is_logged_under_its_module(caplog):
    with caplog.at_level(logging.INFO, logger="wfc3gwcs"):
        wfc3gwcs.wcs_from_exposure(wfc3gwcs.wcs.bundled_exposure_path())
    names = {r.name for r in caplog.records if "pointing fit" in r.getMessage()}
    assert names == {"wfc3gwcs.pointing.fit"}, names
