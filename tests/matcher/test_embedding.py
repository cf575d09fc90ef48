"""Loading the text model: local path, bundled copy, clear errors; the per-text cache."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from iros.matcher.embedding import (
    MINILM_REPO_ID,
    CachedEmbedder,
    bundled_minilm_dir,
    load_text_embedder,
    resolve_text_model,
)
from iros.shared.config.base import ModelRef
from iros.shared.models import ModelNotFound

pytestmark = pytest.mark.unit


def test_local_path_loads_a_random_weight_model_of_minilm_architecture(tiny_ref: ModelRef) -> None:
    embedder = load_text_embedder(tiny_ref)
    vectors = embedder.embed(["a floor on the left", "a wall in front", "a floor on the left"])
    assert vectors.shape == (3, 32)
    assert np.allclose(np.linalg.norm(vectors, axis=1), 1.0, atol=1e-5)
    assert np.allclose(vectors[0], vectors[2])  # deterministic
    assert embedder.embed([]).shape == (0, 32)


def test_default_repo_id_falls_back_to_the_bundled_package(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setenv("HF_HUB_CACHE", str(tmp_path / "empty-cache"))
    bundled = bundled_minilm_dir()
    assert bundled is not None and (bundled / "model.safetensors").is_file()
    assert resolve_text_model(ModelRef(repo_id=MINILM_REPO_ID)) == bundled


def test_missing_model_names_the_field_and_the_fix(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("HF_HUB_CACHE", str(tmp_path / "empty-cache"))
    with pytest.raises(ModelNotFound, match=r"matcher\.text_model.*huggingface-cli download"):
        resolve_text_model(ModelRef(repo_id="someone/other-model"))
    with pytest.raises(ModelNotFound, match=r"matcher\.text_model.*missing"):
        resolve_text_model(ModelRef(path=tmp_path / "nowhere", repo_id=None))


def test_cache_embeds_each_text_once(tiny_ref: ModelRef) -> None:
    cached = CachedEmbedder(load_text_embedder(tiny_ref), max_entries=16)
    first = cached.embed(["floor left", "wall front"])
    again = cached.embed(["wall front", "floor left", "floor left"])
    assert cached.misses == 2 and cached.hits == 3
    assert np.allclose(again[0], first[1]) and np.allclose(again[1], first[0])
