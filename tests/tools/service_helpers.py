"""Shared pieces of the service tests: problem documents and a `resolver serve` subprocess."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[2]
PROBLEMS = ROOT / "problems"
START_TIMEOUT = 90.0


def line_document(samples: int = 200, y_end: float = 0.3, name: str = "line") -> dict:
    """A feasible line in front of the robot, hand pointing down."""
    return {
        "schema_version": 1,
        "name": name,
        "description": "A line in front of the robot.",
        "arm": {"preset": "iiwa14"},
        "task": {
            "line": {
                "start": {"position": [0.5, -0.3, 0.4], "rpy_deg": [180, 0, 0]},
                "end": {"position": [0.5, y_end, 0.4], "rpy_deg": [180, 0, 0]},
                "speed": 0.1,
                "samples": samples,
            }
        },
    }


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def children(pid: int) -> list[int]:
    """Pids of the direct children of ``pid`` (Linux /proc)."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        with contextlib.suppress(OSError, IndexError, ValueError):
            stat = (entry / "stat").read_text()
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(entry.name))
    return out


def alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


class Server:
    """``python -m resolver.tools.cli serve`` on a free loopback port; stops itself on exit."""

    def __init__(self, data: Path, *args: str, token: str | None = None) -> None:
        self.data = data
        self.args = args
        self.token = token
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.process: subprocess.Popen | None = None

    def start(self) -> Server:
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        env.pop("RESOLVER_TOKEN", None)
        command = [sys.executable, "-m", "resolver.tools.cli", "serve", "--port", str(self.port)]
        command += ["--data", str(self.data), *self.args]
        if self.token:
            command += ["--token", self.token]
        self.log = open(self.data / f"server-{self.port}.log", "ab")  # noqa: SIM115
        self.process = subprocess.Popen(command, env=env, stdout=self.log, stderr=self.log)
        deadline = time.monotonic() + START_TIMEOUT
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"the server exited: {(self.data / self.log.name).read_text()}")
            with contextlib.suppress(httpx.HTTPError):
                if httpx.get(self.url + "/v1/health", timeout=2).status_code == 200:
                    return self
            time.sleep(0.2)
        self.stop()
        raise RuntimeError(f"the server did not answer within {START_TIMEOUT} s")

    def kill(self) -> list[int]:
        """SIGKILL the server; the pids its workers had."""
        workers = children(self.process.pid)
        self.process.send_signal(signal.SIGKILL)
        self.process.wait(10)
        return workers

    def stop(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(20)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(10)
        self.log.close()

    def __enter__(self) -> Server:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
