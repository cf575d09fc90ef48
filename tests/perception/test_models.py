"""Model loading: local dirs and the HF cache layout, clear errors, tiny real-class models."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from iros.perception.encoders import SiglipEncoder
from iros.perception.loading import build_perception
from iros.perception.ocr import DoctrReader, RapidOcrReader
from iros.perception.segmentation import SegformerSegmenter
from iros.shared.config.base import ModelRef
from iros.shared.config.perception import PerceptionSettings
from iros.shared.models import ModelNotFound, resolve_model_dir

from .corridor_scenes import frame_set, junction, render
from .tiny_models import DET_ARCH, RECO_ARCH, save_random_doctr, save_tiny_segformer, save_tiny_siglip

pytestmark = pytest.mark.unit

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def model_dirs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("models")
    return {
        "siglip": save_tiny_siglip(root / "siglip"),
        "siglip_vision": save_tiny_siglip(root / "siglip_vision", with_text=False),
        "segformer": save_tiny_segformer(root / "segformer"),
        "doctr": save_random_doctr(root / "doctr"),
    }


def test_missing_model_names_the_path_and_the_fetch_command(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("HF_HUB_CACHE", str(tmp_path / "hub"))
    ref = ModelRef(path=tmp_path / "nowhere", repo_id="google/siglip-base-patch16-224")
    with pytest.raises(ModelNotFound) as err:
        resolve_model_dir(ref, "perception.encoder_model")
    message = str(err.value)
    assert "\n" not in message
    assert str(tmp_path / "nowhere") in message and "models--google--siglip-base-patch16-224" in message
    assert "huggingface-cli download google/siglip-base-patch16-224" in message
    assert "perception.encoder_model" in message
    with pytest.raises(ModelNotFound, match="neither path nor repo_id"):
        resolve_model_dir(ModelRef(), "perception.segmentation_model")


def test_hf_cache_layout_is_found_without_network(tmp_path: Path, monkeypatch, model_dirs) -> None:
    hub = tmp_path / "hub"
    repo = hub / "models--google--siglip-base-patch16-224"
    snapshot = repo / "snapshots" / "abc123"
    shutil.copytree(model_dirs["siglip"], snapshot)
    (repo / "refs").mkdir()
    (repo / "refs" / "main").write_text("abc123")
    monkeypatch.setenv("HF_HUB_CACHE", str(hub))
    ref = ModelRef(repo_id="google/siglip-base-patch16-224", device="cpu")
    assert resolve_model_dir(ref, "perception.encoder_model") == snapshot
    encoder = SiglipEncoder.load(ref)
    assert encoder.encode([np.zeros((48, 64, 3), np.uint8)])[0].grid == (4, 4)


def test_tiny_siglip_gives_patch_grid_pooled_and_goal_similarity(model_dirs) -> None:
    encoder = SiglipEncoder.load(ModelRef(path=model_dirs["siglip"], device="cpu"))
    images = [render(junction(), x, 0.0, 0.0).rgb for x in (0.0, 4.0, 8.0)]
    batched = encoder.encode(images)
    single = [encoder.encode([i])[0] for i in images]
    assert [e.patches.shape for e in batched] == [(16, 32)] * 3  # (32/8)^2 patches, hidden 32
    assert all(np.allclose(np.linalg.norm(e.patches, axis=1), 1.0, atol=1e-4) for e in batched)
    for b, s in zip(batched, single, strict=True):  # one batched pass == three single passes
        assert np.allclose(b.patches, s.patches, atol=1e-4) and np.allclose(b.pooled, s.pooled, atol=1e-4)
    similarity = encoder.goal_similarity(batched, "go to room 306")
    assert similarity is not None and 0.0 <= similarity <= 1.0
    vision_only = SiglipEncoder.load(ModelRef(path=model_dirs["siglip_vision"], device="cpu"))
    assert vision_only.goal_similarity(vision_only.encode(images[:1]), "go to room 306") is None


def test_a_directory_of_the_wrong_model_type_is_refused(model_dirs) -> None:
    with pytest.raises(ModelNotFound, match="expected siglip"):
        SiglipEncoder.load(ModelRef(path=model_dirs["segformer"], device="cpu"))


def test_tiny_segformer_segments_each_camera_at_full_size(model_dirs) -> None:
    segmenter = SegformerSegmenter.load(ModelRef(path=model_dirs["segformer"], device="cpu"))
    frames = frame_set(junction(), 3.0, with_labels=False)
    images = [np.zeros((240, 320, 3), np.uint8) + 90, np.zeros((120, 160, 3), np.uint8) + 30]
    masks = segmenter.segment(images, frames.cameras[:2])
    assert [m.shape for m in masks] == [(240, 320), (120, 160)]
    assert all(m.dtype == np.uint8 and m.max() < 150 for m in masks)


def test_random_doctr_predictors_load_through_the_real_code(model_dirs, tmp_path: Path) -> None:
    reader = DoctrReader.load(ModelRef(path=model_dirs["doctr"], device="cpu"), DET_ARCH, RECO_ARCH)
    images = [np.full((96, 128, 3), 200, np.uint8) for _ in range(2)]
    found = reader.read(images)  # one batch, one page per camera
    assert len(found) == 2
    for detections in found:
        for d in detections:
            assert 0.0 <= d.box[0] <= d.box[2] <= 1.0 and 0.0 <= d.confidence <= 1.0
    broken = tmp_path / "broken"
    broken.mkdir()
    shutil.copy(model_dirs["doctr"] / f"{RECO_ARCH}.pt", broken / f"{DET_ARCH}.pt")
    with pytest.raises(ModelNotFound, match=f"{DET_ARCH}.pt does not fit"):
        DoctrReader.load(ModelRef(path=broken, device="cpu"), DET_ARCH, RECO_ARCH)
    (broken / f"{DET_ARCH}.pt").unlink()
    (broken / "other.pt").write_bytes(b"x")
    with pytest.raises(ModelNotFound, match="deploy/fetch-models"):
        DoctrReader.load(ModelRef(path=broken, device="cpu"), DET_ARCH, RECO_ARCH)


def test_rapidocr_reads_text_rendered_on_a_sign() -> None:
    image = np.full((240, 320, 3), 235, np.uint8)
    cv2.putText(image, "306", (120, 140), cv2.FONT_HERSHEY_SIMPLEX, 1.6, (15, 15, 15), 4)
    found = RapidOcrReader().read([image])[0]
    assert any("306" in d.text for d in found), found
    hit = next(d for d in found if "306" in d.text)
    assert hit.box[0] < 0.5 < hit.box[2] and hit.box[1] < 0.55 < hit.box[3]  # where it was drawn


def test_the_full_model_pipeline_builds_from_settings_and_describes_a_key_frame(model_dirs) -> None:
    settings = PerceptionSettings(
        encoder="siglip",
        encoder_model=ModelRef(path=model_dirs["siglip"], device="cpu"),
        segmentation="segformer",
        segmentation_model=ModelRef(path=model_dirs["segformer"], device="cpu"),
        ocr="doctr",
        ocr_model=ModelRef(path=model_dirs["doctr"], device="cpu"),
    )
    perception = build_perception(settings, time.perf_counter)
    frames = frame_set(junction(), 3.0, with_labels=False, cameras=("front", "right"))
    result = perception.process(frames, "go to room 306")
    again = perception.process(frames.model_copy(update={"seq": 1}), "go to room 306")
    perception.close()
    assert result.gate is not None and result.gate.is_key and result.scene is not None
    assert set(result.scene.latency_ms) >= {
        "encoder",
        "kfc",
        "segmentation",
        "vp_zones",
        "ocr",
        "description",
    }
    assert result.scene.goal_similarity is not None
    assert set(result.scene.vanishing_points) == {"front", "right"}
    assert "left camera missing from the frame set" in result.scene.notes
    assert set(result.gate.per_camera) == set() and again.gate is not None
    assert set(again.gate.per_camera) == {"front", "right"} and not again.gate.is_key


def test_device_and_dtype_helpers_follow_the_model_ref() -> None:
    from iros.shared.models import torch_device, torch_dtype

    assert torch_dtype(ModelRef(dtype="bfloat16")) is torch.bfloat16
    assert torch_dtype(ModelRef()) is torch.float32
    assert torch_device(ModelRef(device="cpu")) == "cpu"
    expected = "cuda" if torch.cuda.is_available() else "cpu"
    assert torch_device(ModelRef(device="auto")) == expected
    if not torch.cuda.is_available():
        with pytest.raises(ModelNotFound, match="set device: cpu"):
            torch_device(ModelRef(device="cuda"))
