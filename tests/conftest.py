"""Fixtures shared by the safety tests."""

from __future__ import annotations

from pathlib import Path

import pytest
from safety_harness import NodeFlights


@pytest.fixture
def node_flights(tmp_path: Path) -> NodeFlights:
    """Fly the node against a bridge through a watching relay (``safety_harness.py``)."""
    return NodeFlights(tmp_path)
