"""Field-trial commands against the robot's Docker engine: restart one service, status, logs.

They use the Docker SDK (the `docker` package, extra ``iros-shared[field]``) and the
compose labels, so they work on whatever `docker compose -p iros up` started.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from iros.shared.config import Config

PROJECT_LABEL = "com.docker.compose.project"
SERVICE_LABEL = "com.docker.compose.service"


class EngineUnavailable(RuntimeError):
    """No Docker engine answers (or the SDK is not installed)."""


def docker_client() -> Any:
    try:
        import docker
    except ModuleNotFoundError:
        raise EngineUnavailable("the Docker SDK is not installed: pip install 'iros-shared[field]'") from None
    try:
        client = docker.from_env(timeout=5)
        client.ping()
    except Exception as exc:  # DockerException wraps connection errors of several kinds
        raise EngineUnavailable(
            f"no Docker engine reachable ({type(exc).__name__}); is dockerd running?"
        ) from None
    return client


def service_containers(client: Any, project: str) -> dict[str, Any]:
    found = client.containers.list(all=True, filters={"label": f"{PROJECT_LABEL}={project}"})
    return {c.labels.get(SERVICE_LABEL, c.name): c for c in found}


def _alive(config: Config, timeout: float) -> set[str]:
    from iros.shared.cli import alive_services

    try:
        return set(alive_services(config, timeout))
    except ConnectionError:
        return set()


def cmd_status(args: argparse.Namespace, config: Config) -> int:
    containers = service_containers(docker_client(), args.project)
    alive = _alive(config, 1.0)
    names = sorted(set(containers) | alive)
    print(f"{'service':<12} {'container':<10} {'health':<10} liveliness")
    for name in names:
        c = containers.get(name)
        state = c.status if c is not None else "-"
        health = (
            (c.attrs.get("State", {}).get("Health", {}) or {}).get("Status", "-") if c is not None else "-"
        )
        live = "alive" if name in alive else ("n/a" if name == "router" else "MISSING")
        print(f"{name:<12} {state:<10} {health:<10} {live}")
    return 0


def cmd_restart(args: argparse.Namespace, config: Config) -> int:
    containers = service_containers(docker_client(), args.project)
    if args.name not in containers:
        print(
            f"iros restart: no container for service {args.name!r} in project {args.project!r}",
            file=sys.stderr,
        )
        return 1
    started = time.monotonic()
    containers[args.name].restart(timeout=10)
    deadline = started + args.wait
    while time.monotonic() < deadline:
        if args.name in _alive(config, 0.5):
            print(f"{args.name}: restarted, liveliness back after {time.monotonic() - started:.1f} s")
            return 0
        time.sleep(0.5)
    print(
        f"iros restart: {args.name} restarted but its liveliness token is not back after {args.wait:g} s",
        file=sys.stderr,
    )
    return 1


def cmd_logs(args: argparse.Namespace, config: Config) -> int:
    containers = service_containers(docker_client(), args.project)
    if args.name not in containers:
        print(
            f"iros logs: no container for service {args.name!r} in project {args.project!r}", file=sys.stderr
        )
        return 1
    container = containers[args.name]
    if args.follow:
        for chunk in container.logs(stream=True, follow=True, tail=args.tail):
            sys.stdout.write(chunk.decode("utf-8", "replace"))
            sys.stdout.flush()
    else:
        sys.stdout.write(container.logs(tail=args.tail).decode("utf-8", "replace"))
    return 0


def register(sub: Any, load: Any) -> None:
    """Add status/restart/logs to the `iros` parser; ``load(args)`` returns the Config."""

    def wrap(fn: Any) -> Any:
        def run(args: argparse.Namespace) -> int:
            try:
                return int(fn(args, load(args)))
            except EngineUnavailable as exc:
                print(f"iros {args.command}: {exc}", file=sys.stderr)
                return 3

        return run

    p = sub.add_parser("status", help="each container's state beside its liveliness (Docker engine)")
    p.add_argument("--project", default="iros")
    p.set_defaults(func=wrap(cmd_status))
    p = sub.add_parser("restart", help="restart one service's container and wait for its liveliness")
    p.add_argument("name")
    p.add_argument("--project", default="iros")
    p.add_argument("--wait", type=float, default=120.0, help="seconds to wait for the token")
    p.set_defaults(func=wrap(cmd_restart))
    p = sub.add_parser("logs", help="a service container's logs")
    p.add_argument("name")
    p.add_argument("--project", default="iros")
    p.add_argument("--follow", "-f", action="store_true")
    p.add_argument("--tail", type=int, default=200)
    p.set_defaults(func=wrap(cmd_logs))
