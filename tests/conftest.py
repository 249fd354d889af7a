"""Shared test set-up: the host firmware library is built once per session."""

from __future__ import annotations

import pytest

from tests.firmware.build_helpers import build_host


@pytest.fixture(scope="session", autouse=True)
def host_library() -> None:
    """Runs `make host` so every test sees the current firmware sources."""
    build_host()
