"""Labelled scenes for calibration and evaluation, and their JSON-lines file format.

One record per line::

    {"kind": "t_junction", "scene": {SceneDescription}, "table": {ConditionActionTable},
     "goal": {Goal}, "action": "CCW(90)" | null, "turnover": true}

``action`` is the correct action as a person would choose it (null when only System Two
could know), ``turnover`` whether the scene needs System Two (a junction, a branch: more
than one plausible action) — the labels of the paper's §6 and of the simulator's
``iros.camera.sim.truth.Label``.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from pydantic import ValidationError

from iros.shared.messages import Action, ConditionActionTable, Goal, SceneDescription


@dataclass(frozen=True)
class LabelledScene:
    scene: SceneDescription
    table: ConditionActionTable
    goal: Goal
    action: Action | None
    turnover: bool
    kind: str = "unknown"

    def to_json(self) -> dict[str, object]:
        return {
            "kind": self.kind,
            "scene": self.scene.model_dump(mode="json"),
            "table": self.table.model_dump(mode="json"),
            "goal": self.goal.model_dump(mode="json"),
            "action": str(self.action) if self.action is not None else None,
            "turnover": self.turnover,
        }

    @classmethod
    def from_json(cls, data: dict[str, object]) -> LabelledScene:
        action = data.get("action")
        turnover = data.get("turnover")
        if not isinstance(turnover, bool):
            raise ValueError("field turnover must be true or false")
        if action is not None and not isinstance(action, str):
            raise ValueError("field action must be an action like 'CW(90)' or null")
        return cls(
            scene=SceneDescription.model_validate(data.get("scene")),
            table=ConditionActionTable.model_validate(data.get("table")),
            goal=Goal.model_validate(data.get("goal")),
            action=Action.parse(action) if action is not None else None,
            turnover=turnover,
            kind=str(data.get("kind", "unknown")),
        )


class DatasetError(ValueError):
    """A dataset file that cannot be used; the message names the line and the field."""


def write_dataset(path: Path, records: Iterable[LabelledScene]) -> int:
    path.parent.mkdir(parents=True, exist_ok=True)
    n = 0
    with path.open("w", encoding="utf-8") as out:
        for record in records:
            out.write(json.dumps(record.to_json(), ensure_ascii=False) + "\n")
            n += 1
    return n


def read_dataset(path: Path) -> list[LabelledScene]:
    """Read a JSON-lines dataset (a directory means its ``scenes.jsonl``)."""
    if path.is_dir():
        path = path / "scenes.jsonl"
    if not path.is_file():
        raise DatasetError(f"dataset {path}: no such file; write one with `iros matcher-dataset OUT`")
    records: list[LabelledScene] = []
    with path.open(encoding="utf-8") as lines:
        for number, line in enumerate(lines, start=1):
            if not line.strip():
                continue
            try:
                records.append(LabelledScene.from_json(json.loads(line)))
            except (json.JSONDecodeError, ValidationError, ValueError) as exc:
                first = str(exc).splitlines()[0]
                raise DatasetError(f"dataset {path} line {number}: {first}") from None
    if not records:
        raise DatasetError(f"dataset {path}: no records")
    return records
