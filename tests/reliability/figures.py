"""Measured figures of the fault tests, printed and appended to a JSON-lines file.

``IROS_RELIABILITY_FIGURES=path`` collects them (docs/reliability.md is written from such
a run); without it they only go to stdout (``pytest -s`` shows them).
"""

from __future__ import annotations

import json
import os
import time


def report(fault: str, figure: str, value: float, bound: float, unit: str = "s") -> None:
    line = {"fault": fault, "figure": figure, "value": round(value, 3), "bound": bound, "unit": unit}
    print(f"FIGURE {fault}: {figure} = {value:.3f} {unit} (bound {bound:g} {unit})")
    path = os.environ.get("IROS_RELIABILITY_FIGURES")
    if path:
        with open(path, "a") as handle:
            handle.write(json.dumps({**line, "t": time.time()}) + "\n")
