"""Shared fixtures: every test builds its own registry (only discovery tests load entry points
on purpose, but the in-tree plugins are found the same way a third party's are)."""

from __future__ import annotations

import pytest

import landing
from landing.registry import build_registry


@pytest.fixture
def registry():
    return build_registry()


@pytest.fixture
def case():
    return landing.get_case("simulation-rpm1.6")
