"""Fixtures shared by the service tests."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.services.sync.helpers import Rig


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[Rig]:
    """The STM32 twin and services of one test as real processes on the test's own loopback bus."""
    r = Rig(tmp_path)
    yield r
    r.close()
