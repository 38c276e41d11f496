"""Shared fixtures. Synthetic images come from :mod:`mcdf.testing`."""

from __future__ import annotations

import pytest

from mcdf import testing
from mcdf.pluginmanager import default_registry


@pytest.fixture
def smiley():
    """128x128 transparent sprite with a black outline and three colours."""
    return testing.smiley(128)


@pytest.fixture
def registry():
    return default_registry()
