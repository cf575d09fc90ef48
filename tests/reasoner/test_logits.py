"""The action trie and logits processor on Gemma3's real vocabulary, and forced endings."""

from __future__ import annotations

import math
from typing import Any

import pytest
import torch

from iros.reasoner.actions import allowed_action, find_final_action
from iros.reasoner.generate import Decoder, ThinkSettings
from iros.reasoner.logits import ActionLogitsProcessor, ActionTrie, end_token_ids
from iros.reasoner.prompts import think_prompt
from iros.reasoner.random_model import random_gemma3
from tests.reasoner.scenes import GOAL, t_junction

pytestmark = pytest.mark.unit


def _paths(trie: ActionTrie) -> list[list[int]]:
    out: list[list[int]] = []

    def walk(node: Any, path: list[int]) -> None:
        if node.terminal:
            out.append(path)
        for token, child in node.children.items():
            walk(child, [*path, token])

    walk(trie.root, [])
    return out


def test_every_trie_path_spells_a_valid_action(tokenizer: Any) -> None:
    trie = ActionTrie.from_tokenizer(tokenizer, turn_degrees=(45, 90))
    paths = _paths(trie)
    assert len(paths) == 7 * 3  # seven answers, after a newline, a space or nothing
    for path in paths:
        action = find_final_action(tokenizer.decode(path))
        assert action is not None and allowed_action(action, (45, 90)), tokenizer.decode(path)
    assert trie.depth <= 12  # the bound on forced tokens after a restore
    assert 106 in trie.end_ids  # Gemma3's <end_of_turn>


def test_end_tokens_of_the_real_tokenizer(tokenizer: Any) -> None:
    ids = end_token_ids(tokenizer)
    assert tokenizer.convert_ids_to_tokens(ids) == ["<eos>", "<end_of_turn>"]


def _processor(trie: ActionTrie, **kw: Any) -> ActionLogitsProcessor:
    return ActionLogitsProcessor(trie, prompt_length=3, budget=10, suppress_from=0.8, **kw)


def test_before_suppression_only_ending_without_an_action_is_banned(tokenizer: Any) -> None:
    trie = ActionTrie.from_tokenizer(tokenizer)
    scores = torch.randn(1, len(tokenizer))
    out = _processor(trie)(torch.tensor([[5, 6, 7, 100, 200]]), scores)
    assert all(math.isinf(out[0, i]) for i in trie.end_ids)
    keep = torch.ones(scores.shape[1], dtype=torch.bool)
    keep[list(trie.end_ids)] = False
    assert torch.equal(out[0, keep], scores[0, keep])


def test_suppression_grows_and_lets_an_action_token_win_at_the_budget_end(tokenizer: Any) -> None:
    trie = ActionTrie.from_tokenizer(tokenizer)
    proc = _processor(trie)
    allowed = list(trie.root.children)
    torch.manual_seed(0)
    scores = torch.randn(1, len(tokenizer)) * 5
    scores[0, allowed] = -20.0  # the model would rather say anything else
    picked = []
    for step in (8, 9):  # suppression starts at 0.8 x 10 = step 8; step 9 is the last
        ids = torch.tensor([[1, 2, 3] + [300] * step])
        picked.append(int(proc(ids, scores).argmax()))
    assert picked[0] not in allowed
    assert picked[1] in allowed


def test_inside_a_partial_answer_only_its_continuations_are_allowed(tokenizer: Any) -> None:
    trie = ActionTrie.from_tokenizer(tokenizer)
    partial = tokenizer.encode("\nACTION: C", add_special_tokens=False)
    tokens, complete = trie.allowed([500, 600, *partial])
    assert not complete
    texts = {tokenizer.decode([*partial, t]) for t in tokens}
    assert texts and all(t.startswith("\nACTION: C") for t in texts)
    proc = ActionLogitsProcessor(trie, prompt_length=0, budget=10, force=True)
    out = proc(torch.tensor([[500, 600, *partial]]), torch.zeros(1, len(tokenizer)))
    assert int(torch.isfinite(out).sum()) == len(tokens)


def _suffix(processor: Any, scene_seq: int = 7) -> tuple[dict[str, Any], int]:
    prompt = think_prompt(processor, GOAL, None, t_junction("A301-A310 <-").sentences(), cameras=[])
    ids = processor.tokenizer(prompt.text, add_special_tokens=False, return_tensors="pt")
    return {"input_ids": ids["input_ids"]}, int(ids["input_ids"].shape[1])


def test_every_generation_ends_in_a_valid_action_within_budget_plus_bound(tiny_vlm: Any) -> None:
    tokenizer = tiny_vlm.processor.tokenizer
    trie = ActionTrie.from_tokenizer(tokenizer)
    inputs, _ = _suffix(tiny_vlm.processor)
    budget = 16
    models = [tiny_vlm.model]
    for seed in (1, 2):  # fresh random weights, scaled as the saved tiny model's
        models.append(random_gemma3(tiny_vlm.model.config, seed=seed))
    for m_index, model in enumerate(models):
        decoder = Decoder(model, tokenizer, trie)
        for seed in range(6):
            settings = ThinkSettings(budget=budget, temperature=1.0 if seed else 0.0, seed=seed)
            result = decoder.think(inputs, settings)
            assert result.action is not None and allowed_action(result.action), (m_index, seed, result.text)
            assert result.stats.tokens <= budget + trie.depth
            assert find_final_action(result.text) == result.action
