"""Shared fixtures."""

from __future__ import annotations

import numpy as np
import pytest

import wfc3gwcs


@pytest.fixture(params=[(f, c) for f in wfc3gwcs.FILTERS for c in (1, 2)],
                ids=lambda fc: f"{fc[0]}-chip{fc[1]}")
def filter_chip(request):
    """Every (filter, chip) of the bundled solution."""
    return request.param


@pytest.fixture
def rng():
    return np.random.default_rng(20110622)
