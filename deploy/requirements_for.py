#!/usr/bin/env python3
"""Print the third-party requirements of one service image (iros-shared + the service).

One source of truth for images and the Makefile: each distribution's pyproject.toml.
``--exclude torch torchvision`` leaves out what an L4T PyTorch base image already has;
``--no-deps`` prints the packages a distribution lists under ``[tool.iros] no_deps`` (those
installed without their own requirements, e.g. rapidocr-onnxruntime).
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10 (JetPack 6)
    import tomli as tomllib  # type: ignore[no-redef]

REPO = Path(__file__).resolve().parents[1]


def distribution_dir(name: str) -> Path:
    return REPO / "shared" if name == "shared" else REPO / "services" / name


def pyproject(name: str) -> dict:
    path = distribution_dir(name) / "pyproject.toml"
    if not path.is_file():
        raise SystemExit(f"requirements_for: no distribution {name!r} ({path} missing)")
    return tomllib.loads(path.read_text())


def requirement_name(requirement: str) -> str:
    return re.split(r"[\s<>=!~;\[]", requirement, maxsplit=1)[0].lower().replace("_", "-")


def requirements(service: str, exclude: set[str]) -> list[str]:
    out: list[str] = []
    for dist in ("shared", service):
        for req in pyproject(dist)["project"].get("dependencies", []):
            name = requirement_name(req)
            if name.startswith("iros-") or name in exclude:
                continue
            if req not in out:
                out.append(req)
    return out


def no_deps(names: list[str]) -> list[str]:
    out: list[str] = []
    for dist in names:
        out += pyproject(dist).get("tool", {}).get("iros", {}).get("no_deps", [])
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("service", nargs="+", help="service name(s), e.g. executor")
    parser.add_argument("--exclude", nargs="*", default=[], help="requirement names to leave out")
    parser.add_argument("--no-deps", action="store_true", help="print the no-deps packages instead")
    args = parser.parse_args()
    if args.no_deps:
        lines = no_deps(args.service)
    else:
        lines = []
        for service in args.service:
            lines += [r for r in requirements(service, {e.lower() for e in args.exclude}) if r not in lines]
    sys.stdout.write("".join(f"{line}\n" for line in lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
