"""Fixtures of the reasoner tests: the real Gemma3 tokenizer and a tiny random Gemma3."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest

TOKENIZER_DIR = Path(
    os.environ.get(
        "IROS_GEMMA3_TOKENIZER", Path(__file__).resolve().parents[2] / ".cache" / "gemma3-tokenizer"
    )
)


@pytest.fixture(scope="session")
def tokenizer_dir() -> Path:
    if not (TOKENIZER_DIR / "tokenizer.json").is_file():
        pytest.skip(
            f"Gemma3 tokenizer not in {TOKENIZER_DIR}; run services/reasoner/fetch_tokenizer.sh "
            "(the Makefile install step does)"
        )
    return TOKENIZER_DIR


@pytest.fixture(scope="session")
def tiny_model_dir(tokenizer_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    import torch

    from iros.reasoner.random_model import save_tiny_gemma3

    torch.set_num_threads(1)
    return save_tiny_gemma3(tmp_path_factory.mktemp("tiny-gemma3"), tokenizer_dir, seed=0)


@pytest.fixture(scope="session")
def tiny_vlm(tiny_model_dir: Path) -> Any:
    """The tiny model loaded through the service's own loader (local path, CPU, float32)."""
    from iros.reasoner.loading import load_vlm
    from iros.shared.config.base import ModelRef

    return load_vlm(ModelRef(path=tiny_model_dir, dtype="float32", device="cpu"))


@pytest.fixture(scope="session")
def tokenizer(tiny_vlm: Any) -> Any:
    return tiny_vlm.processor.tokenizer
