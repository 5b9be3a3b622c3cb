"""Check the environment holds exactly the versions pinned by a constraints file.

Usage: ``python .ci/check_minimum_versions.py .ci/minimum-constraints.txt`` (run by
``.ci/run`` in the minimum-versions environment, so its tests really ran on those
versions; that the pins are the lower bounds ``pyproject.toml`` declares is checked by
``tests/project/test_packaging.py``).
"""

from __future__ import annotations

import sys
from importlib.metadata import version
from pathlib import Path

from packaging.requirements import Requirement


def main(path: str) -> int:
    wrong = []
    for line in Path(path).read_text().splitlines():
        line = line.split("#")[0].strip()
        if not line:
            continue
        req = Requirement(line)
        installed = version(req.name)
        if not req.specifier.contains(installed, prereleases=True):
            wrong.append(f"{req.name} {installed} (pinned {req.specifier})")
        else:
            print(f"{req.name} {installed}")
    if wrong:
        print("not the pinned versions:", *wrong, sep="\n  ", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
