"""Random-weight Gemma3 models of the real architecture, for tests and timing.

Random weights of an architecture cost the same FLOPs as trained ones (DESIGN.md §4), so
a tiny one exercises every code path of the real loader on a CPU in seconds, and the full
4B one times decoding on a GPU. The processor is built from Gemma3's real tokenizer
(``services/reasoner/fetch_tokenizer.sh``), so prompts and action tokens are the real ones.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

TINY_IMAGE_SIZE = 32
TINY_PATCH_SIZE = 8
TINY_TOKENS_PER_IMAGE = 4  # (32 / 8)^2 = 16 patches pooled 2x2 -> 4 soft tokens


def gemma3_4b_config_kwargs() -> dict[str, Any]:
    """The architecture of google/gemma-3-4b-it (its config.json), without the weights."""
    return {
        "text_config": {
            "hidden_size": 2560,
            "intermediate_size": 10240,
            "num_hidden_layers": 34,
            "num_attention_heads": 8,
            "num_key_value_heads": 4,
            "head_dim": 256,
            "query_pre_attn_scalar": 256,
            "sliding_window": 1024,
            "vocab_size": 262208,
            "rope_parameters": {
                "full_attention": {"rope_type": "linear", "factor": 8.0, "rope_theta": 1000000.0},
                "sliding_attention": {"rope_type": "default", "rope_theta": 10000.0},
            },
        },
        "vision_config": {
            "hidden_size": 1152,
            "intermediate_size": 4304,
            "num_hidden_layers": 27,
            "num_attention_heads": 16,
            "image_size": 896,
            "patch_size": 14,
            "vision_use_head": False,
        },
        "mm_tokens_per_image": 256,
        "image_token_index": 262144,
        "boi_token_index": 255999,
        "eoi_token_index": 256000,
    }


def gemma3_270m_text_kwargs() -> dict[str, Any]:
    """The text tower of google/gemma-3-270m (its config.json): the smallest released Gemma3,
    18 layers of hidden 640 under the same 262k vocabulary. On a CPU it has the real models'
    proportions where the toy configs do not: most of a prefill is in the layers, not in the
    vocabulary projection (a hidden-512 6-layer toy spends half its reused prefill there)."""
    layers = 18
    return {
        "vocab_size": 262208,
        "hidden_size": 640,
        "intermediate_size": 2048,
        "num_hidden_layers": layers,
        "num_attention_heads": 4,
        "num_key_value_heads": 1,
        "head_dim": 256,
        "query_pre_attn_scalar": 256,
        "sliding_window": 512,
        # five sliding-window layers, then one global one (sliding_window_pattern 6)
        "layer_types": ["full_attention" if (i + 1) % 6 == 0 else "sliding_attention" for i in range(layers)],
        "max_position_embeddings": 32768,
        "rope_parameters": {
            "full_attention": {"rope_type": "default", "rope_theta": 1000000.0},
            "sliding_attention": {"rope_type": "default", "rope_theta": 10000.0},
        },
    }


def tiny_gemma3_config(
    vocab_size: int = 262208,
    *,
    layers: int = 2,
    hidden: int = 32,
    heads: int = 2,
    kv_heads: int = 1,
    head_dim: int = 16,
) -> Any:
    """A Gemma3Config with the real vocabulary and special-token ids but small layers."""
    from transformers import Gemma3Config

    pattern = ["sliding_attention", "full_attention"]
    return Gemma3Config(
        text_config={
            "vocab_size": vocab_size,
            "hidden_size": hidden,
            "intermediate_size": hidden * 4,
            "num_hidden_layers": layers,
            "num_attention_heads": heads,
            "num_key_value_heads": kv_heads,
            "head_dim": head_dim,
            "query_pre_attn_scalar": head_dim,
            "sliding_window": 64,
            "layer_types": [pattern[i % 2] for i in range(layers)],
            "max_position_embeddings": 4096,
        },
        vision_config={
            "hidden_size": 16,
            "intermediate_size": 32,
            "num_hidden_layers": 1,
            "num_attention_heads": 2,
            "image_size": TINY_IMAGE_SIZE,
            "patch_size": TINY_PATCH_SIZE,
            "vision_use_head": False,
        },
        mm_tokens_per_image=TINY_TOKENS_PER_IMAGE,
        image_token_index=262144,
        boi_token_index=255999,
        eoi_token_index=256000,
    )


def gemma3_processor(tokenizer_dir: Path, *, image_size: int, tokens_per_image: int) -> Any:
    """Gemma3's processor from the real tokenizer files, at the given image resolution."""
    from transformers import AutoTokenizer, Gemma3ImageProcessor, Gemma3Processor

    tokenizer = AutoTokenizer.from_pretrained(str(tokenizer_dir))
    image_processor = Gemma3ImageProcessor(size={"height": image_size, "width": image_size})
    return Gemma3Processor(
        image_processor=image_processor,
        tokenizer=tokenizer,
        chat_template=tokenizer.chat_template,
        image_seq_length=tokens_per_image,
    )


def random_gemma3(config: Any, *, seed: int = 0) -> Any:
    """A Gemma3ForConditionalGeneration with random weights, in eval mode."""
    import torch
    from transformers import Gemma3ForConditionalGeneration

    torch.manual_seed(seed)
    model = Gemma3ForConditionalGeneration(config)
    # Random init puts every logit near zero; scale the tied embeddings so that a random
    # model has opinions (peaked distributions), as a trained one does.
    with torch.no_grad():
        model.get_input_embeddings().weight.mul_(40.0)
    return model.eval()


def save_tiny_gemma3(directory: Path, tokenizer_dir: Path, *, seed: int = 0, **config: Any) -> Path:
    """Build a tiny random Gemma3ForConditionalGeneration + processor and save both."""
    processor = gemma3_processor(
        tokenizer_dir, image_size=TINY_IMAGE_SIZE, tokens_per_image=TINY_TOKENS_PER_IMAGE
    )
    model = random_gemma3(tiny_gemma3_config(**config), seed=seed)
    directory.mkdir(parents=True, exist_ok=True)
    model.save_pretrained(str(directory))
    processor.save_pretrained(str(directory))
    return directory


def junction_think_request(index: int, rng: Any, *, width: int, height: int) -> Any:
    """A timing workload: a think at a signed junction, three random camera images of
    ``width`` x ``height``, the rule table for "go to room 306" (benchmarks, CPU and GPU)."""
    from iros.reasoner import rules
    from iros.shared.images import camera_image
    from iros.shared.messages import FrameSet, Goal, OcrText, SceneDescription, SpatialFact, ThinkRequest

    goal = Goal(id="trip", text="go to room 306", destination_text="306")
    cams = [
        camera_image(name, rng.integers(0, 255, (height, width, 3), dtype="uint8"))
        for name in ("left", "front", "right")
    ]
    scene = SceneDescription(
        seq=index,
        stamp=float(index),
        spatial=[
            SpatialFact(label="floor", camera="left", side="front", region="distant", coverage=0.3),
            SpatialFact(label="floor", camera="right", side="front", region="distant", coverage=0.3),
            SpatialFact(label="wall", camera="front", side="front", region="distant", coverage=0.6),
        ],
        texts=[OcrText(text="A301-A310 <-", camera="front", box=(0.4, 0.2, 0.6, 0.3), confidence=0.9)],
    )
    return ThinkRequest(
        request_id=f"r{index}",
        goal=goal,
        scene=scene,
        frames=FrameSet(seq=index, stamp=float(index), cameras=cams),
        table=rules.make_table(goal, request_id="table"),
    )
