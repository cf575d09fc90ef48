"""Tiny random-weight models of the real architecture classes, saved like the real ones.

The loading code under test reads them exactly as it reads the downloaded models:
SigLIP / SegFormer directories from save_pretrained, docTR state dicts named by arch.
"""

from __future__ import annotations

from pathlib import Path

import torch

from iros.shared import ade20k


def save_tiny_siglip(directory: Path, *, with_text: bool = True) -> Path:
    from tokenizers import Tokenizer, models, pre_tokenizers
    from transformers import (
        PreTrainedTokenizerFast,
        SiglipConfig,
        SiglipImageProcessor,
        SiglipModel,
        SiglipVisionConfig,
        SiglipVisionModel,
    )

    torch.manual_seed(0)
    vision = {
        "image_size": 32,
        "patch_size": 8,
        "hidden_size": 32,
        "intermediate_size": 37,
        "num_hidden_layers": 1,
        "num_attention_heads": 2,
    }
    words = ["<pad>", "<unk>", "go", "to", "room", "306", "the", "door", "a", "of"]
    if with_text:
        text = {
            "vocab_size": len(words),
            "hidden_size": 32,
            "intermediate_size": 37,
            "num_hidden_layers": 1,
            "num_attention_heads": 2,
            "max_position_embeddings": 16,
            "pad_token_id": 0,
        }
        model = SiglipModel(SiglipConfig(text_config=text, vision_config=vision))
    else:
        model = SiglipVisionModel(SiglipVisionConfig(**vision))
    model.save_pretrained(directory)
    SiglipImageProcessor(size={"height": 32, "width": 32}).save_pretrained(directory)
    if with_text:
        vocab = {w: i for i, w in enumerate(words)}
        backend = Tokenizer(models.WordLevel(vocab=vocab, unk_token="<unk>"))
        backend.pre_tokenizer = pre_tokenizers.Whitespace()
        tokenizer = PreTrainedTokenizerFast(tokenizer_object=backend, pad_token="<pad>", unk_token="<unk>")
        tokenizer.save_pretrained(directory)
    return directory


def save_tiny_segformer(directory: Path) -> Path:
    from transformers import SegformerConfig, SegformerForSemanticSegmentation, SegformerImageProcessor

    torch.manual_seed(0)
    id2label = {i: ade20k.NAMES.get(i, f"class{i}") for i in range(150)}
    config = SegformerConfig(
        num_encoder_blocks=2,
        depths=[1, 1],
        sr_ratios=[2, 1],
        hidden_sizes=[8, 16],
        patch_sizes=[7, 3],
        strides=[4, 2],
        num_attention_heads=[1, 1],
        mlp_ratios=[2, 2],
        decoder_hidden_size=16,
        num_labels=150,
        id2label=id2label,
        label2id={v: k for k, v in id2label.items()},
    )
    SegformerForSemanticSegmentation(config).save_pretrained(directory)
    SegformerImageProcessor(size={"height": 64, "width": 64}).save_pretrained(directory)
    return directory


DET_ARCH = "db_mobilenet_v3_large"
RECO_ARCH = "crnn_mobilenet_v3_small"


def save_random_doctr(directory: Path) -> Path:
    """Random-weight docTR models of the paper's architectures (no download: pretrained=False)."""
    from doctr.models import detection, recognition

    torch.manual_seed(0)
    directory.mkdir(parents=True, exist_ok=True)
    det = getattr(detection, DET_ARCH)(pretrained=False, pretrained_backbone=False)
    reco = getattr(recognition, RECO_ARCH)(pretrained=False, pretrained_backbone=False)
    torch.save(det.state_dict(), directory / f"{DET_ARCH}.pt")
    torch.save(reco.state_dict(), directory / f"{RECO_ARCH}.pt")
    return directory
