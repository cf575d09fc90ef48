"""Decoding on a tiny random Gemma3: KV restore, prefix reuse, tables, the backend."""

from __future__ import annotations

from typing import Any

import pytest
import torch

from iros.reasoner.actions import find_final_action
from iros.reasoner.backends import BadRequest, VLMBackend
from iros.reasoner.generate import Decoder, ThinkSettings
from iros.reasoner.logits import ActionTrie
from iros.reasoner.prompts import think_prompt
from iros.reasoner.random_model import TINY_TOKENS_PER_IMAGE
from iros.reasoner.table import TableGenerationFailed
from iros.shared.config import ReasonerSettings
from iros.shared.messages import CameraImage, FrameSet, TableRequest, ThinkRequest
from tests.reasoner.scenes import GOAL, frames, t_junction

pytestmark = pytest.mark.unit


def _settings(**over: Any) -> ReasonerSettings:
    base = {"backend": "gemma3", "token_budget": 24, "table_max_tokens": 16, "table_retries": 2}
    base.update(over)
    return ReasonerSettings(**base)


def _text_inputs(processor: Any, sentences: list[str]) -> dict[str, Any]:
    prompt = think_prompt(processor, GOAL, None, sentences, cameras=[])
    return {
        "input_ids": processor.tokenizer(prompt.text, add_special_tokens=False, return_tensors="pt")[
            "input_ids"
        ]
    }


def test_budget_spent_restores_the_checkpoint_and_forces_an_action(tiny_vlm: Any) -> None:
    tokenizer = tiny_vlm.processor.tokenizer
    trie = ActionTrie.from_tokenizer(tokenizer)
    decoder = Decoder(tiny_vlm.model, tokenizer, trie)
    inputs = _text_inputs(tiny_vlm.processor, t_junction("A301-A310 <-").sentences())
    budget = 30
    result = decoder.think(inputs, ThinkSettings(budget=budget, suppress_from=0.8))
    stats = result.stats
    assert stats.restored_at == 24  # the checkpoint where suppression began
    assert result.action is not None
    # Every token decoded counts: the whole budget, then the forced ones after the checkpoint.
    assert 1 <= stats.forced_tokens <= trie.depth
    assert stats.tokens == budget + stats.forced_tokens
    # Resumed, not restarted: one prefill, one decode pass per token after it.
    assert stats.prefill_passes == 1
    assert stats.decode_passes == (budget - 1) + (stats.forced_tokens - 1)
    assert len(result.token_ids) == 24 + stats.forced_tokens
    # The reasoning before the checkpoint is the model's own, as an unconstrained run has it.
    longer = decoder.think(inputs, ThinkSettings(budget=120, suppress_from=0.8))
    assert result.token_ids[:24] == longer.token_ids[:24]
    assert find_final_action(tokenizer.decode(result.token_ids[24:])) == result.action


def test_prefix_reuse_gives_the_same_tokens_as_a_cold_run(tiny_vlm: Any) -> None:
    cold = VLMBackend(_settings(prefix_cache=False), tiny_vlm)
    warm = VLMBackend(_settings(prefix_cache=True), tiny_vlm)
    for seq, sign in ((3, "A301-A310 <-"), (4, "A311-A320 ->")):
        request = ThinkRequest(request_id=f"t{seq}", goal=GOAL, scene=t_junction(sign), frames=frames(seq))
        a = cold.think_result(request)
        b = warm.think_result(request)
        assert a.token_ids == b.token_ids
        assert a.stats.reused_prefix_tokens == 0
        assert b.stats.reused_prefix_tokens > 100
        assert a.stats.prompt_tokens == b.stats.prompt_tokens
    assert warm._prefix is not None  # one prefix for the trip, reused by the second think


def test_think_prompt_on_the_real_vocabulary(tiny_vlm: Any) -> None:
    processor = tiny_vlm.processor
    tokenizer = processor.tokenizer
    prompt = think_prompt(
        processor,
        GOAL,
        None,
        t_junction("A301-A310 <-").sentences(),
        cameras=["left", "front", "right"],
        budget=150,
    )
    assert "'A301-A310 <-' on the front camera, distant." in prompt.suffix
    assert "ACTION: <action>" in prompt.prefix and "under 150 tokens" in prompt.prefix
    backend = VLMBackend(_settings(), tiny_vlm)
    suffix = backend._encode(prompt.suffix, [torch.zeros(8, 8, 3, dtype=torch.uint8).numpy()] * 3)
    ids = suffix["input_ids"][0].tolist()
    assert ids.count(tokenizer.convert_tokens_to_ids("<image_soft_token>")) == 3 * TINY_TOKENS_PER_IMAGE
    assert ids.count(tokenizer.convert_tokens_to_ids("<start_of_image>")) == 3
    prefix_ids = backend._prefix_ids(prompt.prefix)[0].tolist()
    assert prefix_ids[0] == tokenizer.bos_token_id and prefix_ids.count(tokenizer.bos_token_id) == 1
    no_aug = think_prompt(
        processor, GOAL, None, ["A floor is on the left side, immediate."], cameras=[], augment=False
    )
    assert "floor" not in no_aug.suffix
    assert no_aug.prefix == think_prompt(processor, GOAL, None, [], cameras=[]).prefix


def test_backend_think_returns_a_decision_with_stats(tiny_vlm: Any) -> None:
    backend = VLMBackend(_settings(), tiny_vlm)
    request = ThinkRequest(request_id="t1", goal=GOAL, scene=t_junction("A301-A310 <-"), frames=frames(1))
    decision = backend.think(request)
    assert decision.source == "system2" and decision.request_id == "t1"
    assert decision.seq == request.scene.seq
    assert decision.reasoning and find_final_action(decision.reasoning) == decision.action
    for key in ("tokens", "ttft_s", "tokens_per_s", "total_s"):
        assert key in decision.stats
    assert 0 < decision.stats["ttft_s"] <= decision.stats["total_s"]


def test_garbage_tables_are_retried_then_fail_with_the_reason(tiny_vlm: Any) -> None:
    backend = VLMBackend(_settings(table_retries=2), tiny_vlm)
    with pytest.raises(TableGenerationFailed, match="after 3 tries") as info:
        backend.make_table(TableRequest(request_id="tb1", goal=GOAL, frames=frames(2)))
    assert len(info.value.errors) == 3


def test_an_image_that_does_not_decode_is_a_bad_request(tiny_vlm: Any) -> None:
    good = frames(5)
    front = good.camera("front")
    assert front is not None
    broken = CameraImage(**{**front.model_dump(), "data": b"\xff\xd8not a jpeg at all"})
    bad = FrameSet(seq=5, stamp=1.0, cameras=[broken])
    backend = VLMBackend(_settings(), tiny_vlm)
    with pytest.raises(BadRequest, match=r"frames.cameras\[front\]"):
        backend.think(ThinkRequest(request_id="t", goal=GOAL, scene=t_junction(None), frames=bad))


def test_quantised_load_without_its_requirements_is_a_clear_error(tiny_model_dir: Any) -> None:
    from iros.reasoner.loading import ModelLoadError, load_vlm
    from iros.shared.config.base import ModelRef

    with pytest.raises(ModelLoadError, match=r"reasoner.quantization=4bit needs (bitsandbytes|device cuda)"):
        load_vlm(ModelRef(path=tiny_model_dir, dtype="float32", device="cpu"), quantization="4bit")


def test_out_of_memory_while_generating_reports_memory_figures(tiny_vlm: Any) -> None:
    from iros.reasoner.backends import GenerationError

    backend = VLMBackend(_settings(), tiny_vlm)

    def exhausted() -> None:
        raise RuntimeError("CUDA out of memory. Tried to allocate 2.00 GiB")

    with pytest.raises(
        GenerationError, match=r"out of memory during thinking \(host RAM .* GiB free of .* GiB"
    ):
        backend._guard("thinking", exhausted)
    assert backend._prefix is None  # the trip's prefix cache is dropped to free memory
    with pytest.raises(ValueError, match="not memory"):
        backend._guard("thinking", lambda: (_ for _ in ()).throw(ValueError("not memory")))
