"""Finding model weights on disk: a local directory or the Hugging Face cache, never the network.

    from iros.shared.models import ModelNotFound, resolve_model_dir

    directory = resolve_model_dir(settings.encoder_model, "perception.encoder_model")

A :class:`ModelRef` names a ``path`` (a directory with ``config.json`` and weights) and/or a
``repo_id`` looked up in the HF cache layout
(``$HF_HUB_CACHE`` or ``$HF_HOME/hub`` or ``~/.cache/huggingface/hub``, then
``models--org--name/snapshots/<revision>/``). When neither exists the start-up error is one
line that names what was looked for and the command that fetches it on a machine with
internet. torch is imported lazily in the helpers so that the shared package never needs it.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from iros.shared.config.base import ModelRef

__all__ = ["ModelNotFound", "hf_cache_dir", "resolve_model_dir", "torch_device", "torch_dtype"]


class ModelNotFound(ValueError):
    """Weights that are not on this machine; the message is one line saying how to get them."""


def hf_cache_dir() -> Path:
    """The HF hub cache directory, honouring HF_HUB_CACHE and HF_HOME like huggingface_hub."""
    if os.environ.get("HF_HUB_CACHE"):
        return Path(os.environ["HF_HUB_CACHE"]).expanduser()
    if os.environ.get("HF_HOME"):
        return Path(os.environ["HF_HOME"]).expanduser() / "hub"
    return Path("~/.cache/huggingface/hub").expanduser()


def _cached_snapshot(repo_id: str, cache: Path) -> Path | None:
    repo_dir = cache / ("models--" + repo_id.replace("/", "--"))
    # Prefer the revision refs/main points to, then the newest snapshot with a config.
    ref = repo_dir / "refs" / "main"
    if ref.is_file():
        snapshot = repo_dir / "snapshots" / ref.read_text().strip()
        if snapshot.is_dir() and any(snapshot.iterdir()):
            return snapshot
    snapshots = repo_dir / "snapshots"
    if not snapshots.is_dir():
        return None
    candidates = [s for s in snapshots.iterdir() if s.is_dir() and any(s.iterdir())]
    if not candidates:
        return None
    return max(candidates, key=lambda s: s.stat().st_mtime)


def resolve_model_dir(ref: ModelRef, what: str) -> Path:
    """The local directory holding ``ref``'s weights, or raise :class:`ModelNotFound`.

    ``what`` names the setting (e.g. ``perception.encoder_model``) so that the error says
    which field to change.
    """
    looked: list[str] = []
    if ref.path is not None:
        path = Path(ref.path).expanduser()
        if path.is_dir() and any(path.iterdir()):
            return path
        looked.append(f"path {path} ({'empty' if path.is_dir() else 'missing'})")
    if ref.repo_id is not None:
        cache = hf_cache_dir()
        snapshot = _cached_snapshot(ref.repo_id, cache)
        if snapshot is not None:
            return snapshot
        looked.append(f"HF cache {cache}/models--{ref.repo_id.replace('/', '--')}")
    if not looked:
        raise ModelNotFound(f"{what}: neither path nor repo_id is set; set {what}.path to a model directory")
    repo = ref.repo_id or "<org/name>"
    target = ref.path or Path("models") / repo.split("/")[-1]
    raise ModelNotFound(
        f"{what}: model not found ({'; '.join(looked)}); on a machine with internet run "
        f"`huggingface-cli download {repo} --local-dir {target}`, copy it here and set {what}.path"
    )


def torch_device(ref: ModelRef) -> str:
    """``cpu`` or ``cuda``; ``auto`` picks CUDA when torch sees a GPU."""
    if ref.device != "auto":
        if ref.device == "cuda":
            import torch

            if not torch.cuda.is_available():
                raise ModelNotFound("device cuda requested but torch sees no CUDA GPU; set device: cpu")
        return ref.device
    import torch

    return "cuda" if torch.cuda.is_available() else "cpu"


def torch_dtype(ref: ModelRef) -> Any:
    """The ``torch.dtype`` named by ``ref.dtype``."""
    import torch

    return {"float32": torch.float32, "float16": torch.float16, "bfloat16": torch.bfloat16}[ref.dtype]
