"""Loading the VLM: a local directory or the HF cache, dtype/device/quantisation from config.

Gemma3 checkpoints load as ``Gemma3ForConditionalGeneration``; any other image-text-to-text
model loads through ``AutoModelForImageTextToText`` (the design is model-agnostic). Running
out of memory raises :class:`ModelLoadError` with the memory figures, never a hang.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from iros.shared.config.base import ModelRef
from iros.shared.models import ModelNotFound, resolve_model_dir, torch_device, torch_dtype

log = logging.getLogger("iros.reasoner.loading")

Quantization = Literal["none", "8bit", "4bit"]


class ModelLoadError(RuntimeError):
    """The model could not be loaded; the message says why and what to change."""


@dataclass
class LoadedVLM:
    model: Any
    processor: Any
    directory: Path
    device: str
    dtype: str


def memory_report() -> str:
    """Host (and CUDA) memory now, for out-of-memory messages."""
    parts: list[str] = []
    try:
        info = dict(
            (line.split(":")[0], int(line.split()[1]))
            for line in Path("/proc/meminfo").read_text().splitlines()
            if line.split(":")[0] in ("MemTotal", "MemAvailable")
        )
        parts.append(
            f"host RAM {info.get('MemAvailable', 0) / 2**20:.1f} GiB free of "
            f"{info.get('MemTotal', 0) / 2**20:.1f} GiB"
        )
    except (OSError, ValueError, IndexError):
        parts.append("host RAM unknown")
    try:
        import resource

        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
        parts.append(f"this process peak RSS {rss:.1f} GiB")
    except (ImportError, OSError):
        pass
    try:
        import torch

        if torch.cuda.is_available():
            free, total = torch.cuda.mem_get_info()
            used = torch.cuda.max_memory_allocated() / 2**30
            parts.append(
                f"CUDA {free / 2**30:.1f} GiB free of {total / 2**30:.1f} GiB, peak by torch {used:.1f} GiB"
            )
    except (ImportError, RuntimeError):
        pass
    return "; ".join(parts)


def is_out_of_memory(exc: BaseException) -> bool:
    if isinstance(exc, MemoryError):
        return True
    try:
        import torch

        if isinstance(exc, torch.cuda.OutOfMemoryError):
            return True
    except ImportError:
        pass
    text = str(exc).lower()
    return isinstance(exc, RuntimeError) and ("out of memory" in text or "can't allocate memory" in text)


def _quantization_config(quantization: Quantization) -> Any:
    if quantization == "none":
        return None
    try:
        import bitsandbytes  # noqa: F401
        from transformers import BitsAndBytesConfig
    except ImportError:
        raise ModelLoadError(
            f"reasoner.quantization={quantization} needs bitsandbytes, which is not installed "
            "(pip install bitsandbytes, CUDA only); or set reasoner.quantization: none"
        ) from None
    if quantization == "8bit":
        return BitsAndBytesConfig(load_in_8bit=True)
    import torch

    return BitsAndBytesConfig(load_in_4bit=True, bnb_4bit_compute_dtype=torch.bfloat16)


def load_vlm(
    ref: ModelRef, *, quantization: Quantization = "none", what: str = "reasoner.model"
) -> LoadedVLM:
    """Load processor + model from ``ref`` (never the network); raise ModelLoadError/ModelNotFound."""
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    directory = resolve_model_dir(ref, what)
    from transformers import AutoConfig, AutoModelForImageTextToText, AutoProcessor

    device = torch_device(ref)
    dtype = torch_dtype(ref)
    try:
        config = AutoConfig.from_pretrained(str(directory))
    except (OSError, ValueError) as exc:
        raise ModelNotFound(f"{what}: {directory} has no readable config.json ({exc})") from None
    try:
        processor = AutoProcessor.from_pretrained(str(directory))
    except (OSError, ValueError, TypeError) as exc:
        raise ModelLoadError(
            f"{what}: no processor (tokenizer + image processor) in {directory}: {exc}"
        ) from None
    if getattr(processor, "chat_template", None) is None:
        raise ModelLoadError(f"{what}: the processor in {directory} has no chat template")
    if config.model_type == "gemma3":
        from transformers import Gemma3ForConditionalGeneration as model_class
    else:
        model_class = AutoModelForImageTextToText
    kwargs: dict[str, Any] = {"dtype": dtype}
    quant = _quantization_config(quantization)
    if quant is not None:
        if device != "cuda":
            raise ModelLoadError(f"reasoner.quantization={quantization} needs device cuda, not {device}")
        kwargs["quantization_config"] = quant
        kwargs["device_map"] = {"": 0}
    log.info(
        "loading %s (%s) from %s on %s as %s",
        config.model_type,
        model_class.__name__,
        directory,
        device,
        ref.dtype,
    )
    try:
        model = model_class.from_pretrained(str(directory), **kwargs)
        if quant is None:
            model = model.to(device)
    except Exception as exc:
        if is_out_of_memory(exc):
            raise ModelLoadError(
                f"{what}: out of memory loading {directory} as {ref.dtype} on {device} ({memory_report()}); "
                "use a smaller dtype (bfloat16), reasoner.quantization: 4bit, or free memory"
            ) from None
        raise
    model.eval()
    return LoadedVLM(model=model, processor=processor, directory=directory, device=device, dtype=ref.dtype)
