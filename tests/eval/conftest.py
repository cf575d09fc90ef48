"""The cores loaded once for the eval tests (the text model takes seconds to load)."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")


@pytest.fixture(scope="session")
def cores():  # type: ignore[no-untyped-def]
    from iros.eval.runner import load_cores
    from iros.shared.config import load_config

    config = load_config("configs/offline.yaml" if os.path.exists("configs/offline.yaml") else None)
    return load_cores(config)
