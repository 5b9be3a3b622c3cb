"""Module-level task functions for the scheduler tests (worker processes import them)."""

from __future__ import annotations

import os
from typing import Any

__all__ = ["double_or_die", "double_or_raise"]


def double_or_die(item: int, fatal: Any) -> int:
    """``2 * item``; the worker process exits abruptly (as if killed) on ``item == fatal``."""
    if item == fatal:
        os._exit(3)
    return 2 * item


def double_or_raise(item: int, bad: Any) -> int:
    """``2 * item``; raises ``ValueError`` naming the item on ``item == bad``."""
    if item == bad:
        raise ValueError(f"bad item {item}")
    return 2 * item
