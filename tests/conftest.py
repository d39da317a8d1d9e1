"""Shared fixtures."""

from __future__ import annotations

import pytest

from qp_redundancy.control.scene import Scene
from tests.helpers import SCENE


@pytest.fixture
def scene() -> Scene:
    return Scene.load(SCENE)
