"""A whole stack on one machine: an in-process router and each service as a child process.

`iros up` and `iros demo` use it; so do end-to-end tests. Children are fresh interpreters
(``subprocess``, never fork: Zenoh is not fork-safe) in their own process group, so a
Ctrl-C reaches the parent only and the parent stops them in order.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

import zenoh

from iros.shared.runtime import open_router


class Stack:
    def __init__(
        self,
        services: Sequence[str],
        endpoint: str,
        *,
        config_path: str | Path | None = None,
        out: IO[str] | None = None,
        env: dict[str, str] | None = None,
    ) -> None:
        self.services = list(services)
        self.endpoint = endpoint
        self.config_path = Path(config_path).resolve() if config_path else None
        self.out = out if out is not None else sys.stdout
        self.extra_env = env or {}
        self.router: zenoh.Session | None = None
        self.children: dict[str, subprocess.Popen[str]] = {}
        self.exit_codes: dict[str, int] = {}
        self._pumps: list[threading.Thread] = []
        self._lock = threading.Lock()

    def say(self, line: str) -> None:
        with self._lock:
            self.out.write(line + "\n")
            self.out.flush()

    def start(self) -> None:
        self.router = open_router([self.endpoint])
        self.say(f"[router] listening on {self.endpoint}")
        env = dict(os.environ)
        env.update(self.extra_env)
        env["IROS__ZENOH__CONNECT"] = f"[{self.endpoint}]"
        env["IROS__ZENOH__MODE"] = "client"
        env["IROS_EXIT_WITH_PARENT"] = str(os.getpid())  # children stop if we are killed
        if self.config_path is not None:
            env["IROS_CONFIG"] = str(self.config_path)
        width = max(len(s) for s in self.services)
        for name in self.services:
            proc = subprocess.Popen(
                [sys.executable, "-m", "iros.shared.cli", "service", name],
                env=env,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
                bufsize=1,
                start_new_session=True,
            )
            self.children[name] = proc
            pump = threading.Thread(target=self._pump, args=(f"[{name:<{width}}]", proc.stdout), daemon=True)
            pump.start()
            self._pumps.append(pump)

    def _pump(self, prefix: str, stream: Any) -> None:
        for line in iter(stream.readline, ""):
            self.say(f"{prefix} {line.rstrip()}")
        stream.close()

    def poll(self) -> dict[str, int]:
        """Children that exited since the last poll, with their exit codes."""
        exited = {}
        for name, proc in self.children.items():
            if name not in self.exit_codes and proc.poll() is not None:
                self.exit_codes[name] = proc.returncode
                exited[name] = proc.returncode
                self.say(f"[iros] {name} exited with {proc.returncode}")
        return exited

    def all_exited(self) -> bool:
        return len(self.exit_codes) == len(self.children)

    def stop(self, timeout: float = 5.0) -> dict[str, int]:
        """SIGTERM every child, SIGKILL what is left after ``timeout``; close the router."""
        for proc in self.children.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + timeout
        for name, proc in self.children.items():
            try:
                proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            self.exit_codes.setdefault(name, proc.returncode)
        for pump in self._pumps:
            pump.join(1.0)
        if self.router is not None:
            self.router.close()
            self.router = None
        return dict(self.exit_codes)
