"""The ``wfc3gwcs`` command line: one module per sub-command.

Each module in :data:`COMMANDS` defines ``add_parser(subparsers)`` that registers its
sub-command and sets ``func`` (taking the parsed namespace, returning an exit code).
"""

from __future__ import annotations

import argparse
import functools
import importlib
import sys
from collections.abc import Sequence

#: Sub-command modules, in the order ``--help`` lists them.
COMMANDS: tuple[str, ...] = ("demo", "correct", "export", "attach", "update", "restore",
                             "pixmap", "plot")


def build_parser() -> argparse.ArgumentParser:
    """Return the top-level parser with every sub-command registered."""
    from .._version import __version__

    parser = argparse.ArgumentParser(
        prog="wfc3gwcs",
        description="Bellini et al. (2011) WFC3/UVIS distortion solution for astropy/gwcs.",
    )
    parser.add_argument("--version", action="version", version=f"wfc3gwcs {__version__}")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").add_parser(subparsers)
    return parser


#: Python keywords that error messages suggest, and the flag that does the same on the
#: command line (``None``: the same wording is kept).
_FLAGS: tuple[tuple[str, str], ...] = (
    ("overwrite=True", "--overwrite"),
    ("bad_fit='warn'", "--accept-bad-fit"),
    ("bounds_error=False", "--off-chip nan"),
    ("filter=...", "--filter"),
)


@functools.cache
def _command_flags(command: str) -> frozenset[str]:
    parser = build_parser()
    subparsers = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    sub = subparsers.choices[command]
    return frozenset(opt for action in sub._actions for opt in action.option_strings)


def cli_wording(message: str, command: str) -> str:
    """Return ``message`` with the Python keywords it suggests replaced by the flags of
    ``command`` that do the same (only flags the command has)."""
    flags = _command_flags(command)
    for keyword, flag in _FLAGS:
        if keyword in message and flag.split()[0] in flags:
            message = message.replace(keyword, flag)
    return message


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit code (0 success, 2 bad usage or input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, OSError) as exc:
        message = cli_wording(str(exc), args.command)
        print(f"wfc3gwcs {args.command}: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
