"""System Two's backends: the rule-based default and Gemma3 (or any image-text-to-text VLM).

Both answer the same two calls: ``make_table(TableRequest) -> ConditionActionTable`` and
``think(ThinkRequest) -> Decision``. ``should_stop`` lets the service cancel a think that was
superseded or ran past its deadline between two tokens.
"""

from __future__ import annotations

import hashlib
import logging
import time
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np

from iros.reasoner import rules
from iros.reasoner.generate import Decoder, PrefixCache, ThinkResult, ThinkSettings
from iros.reasoner.loading import LoadedVLM, is_out_of_memory, load_vlm, memory_report
from iros.reasoner.logits import ActionTrie
from iros.reasoner.prompts import CAMERA_ORDER, table_prompt, think_prompt
from iros.reasoner.table import generate_valid_table, parse_table
from iros.shared import text as text_grammar
from iros.shared.config import ReasonerSettings
from iros.shared.doors import DoorGeometry
from iros.shared.images import ImageDecodeError, decode_camera
from iros.shared.messages import (
    Action,
    ActionKind,
    ConditionActionTable,
    Decision,
    FrameSet,
    TableRequest,
    ThinkRequest,
)

log = logging.getLogger("iros.reasoner")

StopCheck = Callable[[], bool]


def _never() -> bool:
    return False


class BadRequest(ValueError):
    """A request the backend cannot serve as sent (e.g. an image that does not decode)."""


class GenerationError(RuntimeError):
    """The model failed while generating (e.g. out of memory); the message is readable."""


class Backend(Protocol):
    name: str

    def make_table(self, request: TableRequest, should_stop: StopCheck = _never) -> ConditionActionTable: ...

    def think(self, request: ThinkRequest, should_stop: StopCheck = _never) -> Decision: ...


def _turn(settings: ReasonerSettings) -> int:
    return 90 if 90 in settings.turn_degrees else settings.turn_degrees[-1]


class RuleBackend:
    """The offline default: rules over the goal and System One's text cues (module rules)."""

    name = "rules"

    def __init__(
        self,
        settings: ReasonerSettings,
        clock: Callable[[], float] = time.perf_counter,
        door: DoorGeometry | None = None,
    ) -> None:
        self.settings = settings
        self.clock = clock
        self.door = door  # the matcher's door geometry: Idle only where System One would arrive
        self._pending: dict[str, rules.Direction | None] = {}  # per goal id: the trip's memory

    def make_table(self, request: TableRequest, should_stop: StopCheck = _never) -> ConditionActionTable:
        started = self.clock()
        table = rules.make_table(
            request.goal, request_id=request.request_id, turn_degrees=_turn(self.settings)
        )
        return table.model_copy(update={"generation_s": self.clock() - started})

    def think(self, request: ThinkRequest, should_stop: StopCheck = _never) -> Decision:
        started = self.clock()
        destination = request.table.destination_text if request.table is not None else None
        choice = rules.decide(
            request.goal,
            request.scene,
            destination_text=destination,
            turn_degrees=_turn(self.settings),
            # the matcher carried the planned turn out, or the robot passed it by: no plan left
            pending=None
            if text_grammar.PLAN_ENDED_NOTE in request.scene.notes
            else self._pending.get(request.goal.id),
            door=self.door,
        )
        self._pending = {request.goal.id: choice.pending}  # one trip at a time
        total = self.clock() - started
        return Decision(
            seq=request.scene.seq,
            stamp=request.scene.stamp,
            action=choice.action,
            source="system2",
            reason=f"rules: {choice.reason}"[:2048],
            # a Forward that approaches a turn the sign asked for: the turn, for the matcher
            then=rules.action_for(choice.pending, _turn(self.settings))
            if choice.pending is not None and choice.action.kind is ActionKind.FORWARD
            else None,
            latency_ms=total * 1000.0,
            request_id=request.request_id,
            reasoning=choice.reason,
            stats={"tokens": 0.0, "ttft_s": 0.0, "tokens_per_s": 0.0, "total_s": total},
        )


def memory_cues(notes: Sequence[str], texts: Sequence[str] = ()) -> list[str]:
    """The matcher's trip-memory notes (signs out of view, plates passed) and the sign and
    door-number cues the rule reasoner uses, as sentences for the VLM's prompt."""
    cues = [n for n in notes if n.startswith(text_grammar.MEMORY_NOTE)]
    if sum(1 for t in texts if text_grammar.read(t).ranges) >= 2:
        cues.append(
            "When two sign lines both span the goal's number, follow the one that writes the "
            "goal's number out as an end of its range; else the one with the narrower range."
        )
    if text_grammar.blocked_from_notes(notes):
        cues.append(text_grammar.BLOCKED_NOTE + ": do not answer Forward; turn toward an open side or back.")
    clear = text_grammar.range_from_notes(notes)
    if clear is not None:
        cues.append(
            text_grammar.range_note(clear) + ": where no floor is seen ahead but the range is clear "
            "beyond a metre, it is no dead end yet; answer Forward up to the end before TurnBack."
        )
    if any(n.startswith(text_grammar.PLATES_NOTE) for n in cues):
        cues.append(
            "Door numbers run in order along a corridor (often odd on one side, even on the other): "
            "if the plates passed (in passing order; 'at N m': where that door stands along this "
            "corridor) run toward the goal's number it is ahead; if they run away, it is behind; "
            "at a junction, the arm whose first plate is nearest the goal's number leads to it "
            "(a plate belongs to the arm it is seen in, not to the camera that sees it), and when the "
            "arms read run below and above the goal's number, it is down the one arm not read yet. "
            "Only numbers like the goal's count (as many digits, the same floor); a sign that lists "
            "only rooms already passed is for traffic coming the other way: ignore it."
        )
    if any(n.startswith(text_grammar.JUNCTION_NOTE) for n in cues):
        cues.append(
            "The robot came back to this junction: a way already taken from it led nowhere; "
            "choose an open way not yet taken, if there is one."
        )
    return cues


def frame_images(frames: FrameSet | None, cameras: Sequence[str]) -> tuple[list[str], list[np.ndarray]]:
    """Decode the wanted cameras' JPEGs in left/front/right order; BadRequest names a bad one."""
    if frames is None:
        return [], []
    names: list[str] = []
    images: list[np.ndarray] = []
    for name in CAMERA_ORDER:
        if name not in cameras:
            continue
        image = frames.camera(name)  # type: ignore[arg-type]
        if image is None:
            continue
        try:
            images.append(decode_camera(image))
        except ImageDecodeError as exc:
            raise BadRequest(f"frames.cameras[{name}]: {exc}; send JPEG made by encode_jpeg()") from None
        names.append(name)
    return names, images


class VLMBackend:
    """Gemma3 (or another chat-template VLM) with budgeted, action-forced thinking."""

    name = "gemma3"

    def __init__(
        self, settings: ReasonerSettings, loaded: LoadedVLM, clock: Callable[[], float] = time.perf_counter
    ) -> None:
        self.settings = settings
        self.loaded = loaded
        self.processor = loaded.processor
        self.tokenizer = getattr(loaded.processor, "tokenizer", loaded.processor)
        self.trie = ActionTrie.from_tokenizer(self.tokenizer, turn_degrees=settings.turn_degrees)
        self.decoder = Decoder(loaded.model, self.tokenizer, self.trie, clock=clock)
        self.clock = clock
        self._prefix: PrefixCache | None = None

    @classmethod
    def load(cls, settings: ReasonerSettings) -> VLMBackend:
        return cls(settings, load_vlm(settings.model, quantization=settings.quantization))

    # -- inputs

    def _encode(self, text: str, images: list[np.ndarray]) -> dict[str, Any]:
        # The rendered template already holds <bos>: never add special tokens again.
        return dict(
            self.processor(text=text, images=images or None, add_special_tokens=False, return_tensors="pt")
        )

    def _prefix_ids(self, text: str) -> Any:
        return self.tokenizer(text, add_special_tokens=False, return_tensors="pt")["input_ids"]

    def _guard(self, what: str, run: Callable[[], Any]) -> Any:
        try:
            return run()
        except Exception as exc:
            if not is_out_of_memory(exc):
                raise
            self._prefix = None
            try:
                import torch

                if torch.cuda.is_available():
                    torch.cuda.empty_cache()
            except ImportError:
                pass
            report = memory_report()
            log.error("out of memory during %s: %s", what, report)
            raise GenerationError(
                f"out of memory during {what} ({report}); lower reasoner.token_budget, use fewer "
                "reasoner.think_cameras, or reasoner.quantization: 4bit"
            ) from None

    # -- table

    def make_table(self, request: TableRequest, should_stop: StopCheck = _never) -> ConditionActionTable:
        s = self.settings
        started = self.clock()
        cameras, images = frame_images(request.frames, s.table_cameras)
        prompt = table_prompt(self.processor, request.goal, cameras, s.turn_degrees)
        inputs = self._encode(prompt, images)

        def generate(attempt: int) -> str:
            # The first try is greedy; retries sample so that they can differ.
            temperature = 0.0 if attempt == 0 else s.table_temperature
            text, _stats = self._guard(
                "table generation",
                lambda: self.decoder.complete(
                    inputs,
                    max_new_tokens=s.table_max_tokens,
                    temperature=temperature,
                    seed=s.seed + attempt,
                    should_stop=should_stop,
                ),
            )
            return text

        def parse(text: str) -> ConditionActionTable:
            return parse_table(
                text,
                request_id=request.request_id,
                goal_id=request.goal.id,
                min_pairs=s.table_min_pairs,
                max_pairs=s.table_max_pairs,
                turn_degrees=s.turn_degrees,
                backend=self.name,
            )

        table, tries = generate_valid_table(generate, parse, s.table_retries)
        log.info("table for goal %s in %d tries", request.goal.id, tries)
        return table.model_copy(update={"generation_s": self.clock() - started})

    # -- think

    def _prefix_for(self, text: str) -> PrefixCache:
        key = hashlib.sha256(text.encode()).hexdigest()
        if self._prefix is None or self._prefix.key != key:
            self._prefix = None  # free the old trip's cache before filling the new one
            self._prefix = self.decoder.prefill_prefix(key, self._prefix_ids(text))
        return self._prefix

    def think_result(self, request: ThinkRequest, should_stop: StopCheck = _never) -> ThinkResult:
        s = self.settings
        cameras, images = frame_images(request.frames, s.think_cameras)
        augment = request.augment and s.augment
        prompt = think_prompt(
            self.processor,
            request.goal,
            request.table,
            request.scene.sentences()
            + memory_cues(request.scene.notes, [t.text for t in request.scene.texts]),
            cameras=cameras,
            augment=augment,
            turn_degrees=s.turn_degrees,
            budget=s.token_budget,
        )
        suffix = self._encode(prompt.suffix, images)
        settings = ThinkSettings(
            budget=s.token_budget,
            suppress_from=s.suppress_from,
            margin=s.suppress_margin,
            temperature=s.temperature,
            seed=s.seed,
        )
        if s.prefix_cache:
            prefix = self._guard("prefix prefill", lambda: self._prefix_for(prompt.prefix))
            return self._guard(
                "thinking",
                lambda: self.decoder.think(suffix, settings, prefix=prefix, should_stop=should_stop),
            )
        # Cold: the same token sequence (prefix ids + suffix ids), prefilled in one pass.
        import torch

        prefix_ids = self._prefix_ids(prompt.prefix)
        cold = dict(suffix)
        cold["input_ids"] = torch.cat([prefix_ids, suffix["input_ids"]], dim=1)
        if "token_type_ids" in suffix:
            cold["token_type_ids"] = torch.cat(
                [torch.zeros_like(prefix_ids), suffix["token_type_ids"]], dim=1
            )
        return self._guard("thinking", lambda: self.decoder.think(cold, settings, should_stop=should_stop))

    def think(self, request: ThinkRequest, should_stop: StopCheck = _never) -> Decision:
        result = self.think_result(request, should_stop)
        action = result.action or Action(kind=ActionKind.HOLD)
        reason = f"System Two: {action}" if result.action else "System Two gave no parsable action: hold"
        return Decision(
            seq=request.scene.seq,
            stamp=request.scene.stamp,
            action=action,
            source="system2",
            reason=reason,
            latency_ms=result.stats.total_s * 1000.0,
            request_id=request.request_id,
            reasoning=result.text[-16384:],
            stats=result.stats.as_dict(),
        )


def make_backend(settings: ReasonerSettings, door: DoorGeometry | None = None) -> Backend:
    """The configured backend, loaded (this may take minutes for the 4B model). ``door``: the
    matcher's door geometry (iros.shared.doors.door_geometry(config.matcher)), which the rule
    reasoner's arrival uses; the VLM sees the images itself."""
    if settings.backend == "rules":
        return RuleBackend(settings, door=door)
    return VLMBackend.load(settings)


Gemma3Backend = VLMBackend  # the paper's model; the class serves any chat-template VLM
