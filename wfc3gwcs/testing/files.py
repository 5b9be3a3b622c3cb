"""Writing files the package itself would refuse to write (for the rejection tests)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from asdf import yamlutil

__all__ = ["write_raw"]


def write_raw(path: Path, tagged_tree: Any) -> Path:
    """Write a tagged tree as an ASDF file without any validation (inline arrays only)."""
    text = yaml.dump(tagged_tree, Dumper=yamlutil.AsdfDumper, explicit_start=True,
                     explicit_end=True, version=(1, 1))
    path.write_text("#ASDF 1.0.0\n#ASDF_STANDARD 1.6.0\n" + text)
    return path
