"""Shared fixtures: an in-process Zenoh router on a free loopback port per test."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest

from iros.shared.testing import Router, running_router

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")


@pytest.fixture
def router() -> Iterator[Router]:
    """A real Zenoh router (multicast scouting off) and helpers to make clients of it."""
    with running_router() as r:
        yield r
