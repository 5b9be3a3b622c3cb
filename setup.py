"""The one piece of build configuration ``pyproject.toml`` cannot express (all else is there).

The ASDF schemas have a single copy, the top-level ``schemas/`` folder; the wheel ships it
inside the package as ``wfc3gwcs/asdf/schemas`` through the ``package-dir`` mapping of
``pyproject.toml``. A mapped folder is not found by package discovery, so the package list
is the discovered ``wfc3gwcs*`` packages plus that folder and its sub-folders (as
asdf-transform-schemas does for its ``resources/``).
"""

from setuptools import find_namespace_packages, setup

SCHEMAS = "wfc3gwcs.asdf.schemas"

setup(packages=[*find_namespace_packages(include=["wfc3gwcs*"]), SCHEMAS,
                *(f"{SCHEMAS}.{name}" for name in find_namespace_packages(where="schemas"))])
