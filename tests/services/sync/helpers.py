"""Real processes for the sync and camera tests: the STM32 twin on a pty, services on loopback zenoh."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

from schemas.base import Message
from tests.fixtures.collector import Collector
from tests.fixtures.processes import interrupt
from umi3d.runtime import keys
from umi3d.runtime.bus import Bus, BusConfig
from umi3d.runtime.launcher import free_port
from umi3d.sim.clock import RigClockModel

RIG = "test"


class Rig:
    """Twins and services of one test, all stopped at exit; the test's bus listens, services connect."""

    def __init__(self, run_dir: Path) -> None:
        self.run_dir = run_dir
        self.port = free_port()
        self.bus = Bus(BusConfig(listen=[f"tcp/127.0.0.1:{self.port}"]))
        self.procs: dict[str, subprocess.Popen[str]] = {}

    def start_twin(self, *args: str, t0_ns: int | None = None) -> RigClockModel:
        t0 = t0_ns or time.time_ns()
        log = (self.run_dir / "stm32-twin.log").open("w")
        self.procs["stm32-twin"] = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "services.sync.twin",
                "--run-dir",
                str(self.run_dir),
                "--t0-ns",
                str(t0),
                *args,
            ],
            stdout=log,
            stderr=subprocess.STDOUT,
            text=True,
        )
        deadline = time.monotonic() + 20
        while not (self.run_dir / "stm32").exists():
            assert self.procs["stm32-twin"].poll() is None, (self.run_dir / "stm32-twin.log").read_text()
            assert time.monotonic() < deadline, "twin made no pty link"
            time.sleep(0.05)
        return RigClockModel.load(self.run_dir)

    def start_service(self, service: str, *args: str) -> None:
        log = (self.run_dir / f"{service}.log").open("w")
        self.procs[service] = subprocess.Popen(
            [
                sys.executable,
                "-m",
                f"services.{service}",
                "--rig",
                RIG,
                "--node",
                service,
                "--health-period-s",
                "0.5",
                "--bus.connect",
                json.dumps([f"tcp/127.0.0.1:{self.port}"]),
                *args,
            ],
            stdout=log,
            stderr=subprocess.STDOUT,
            text=True,
        )

    def wait_alive(self, node: str, timeout: float = 30.0) -> None:
        deadline = time.monotonic() + timeout
        while keys.alive(RIG, node) not in self.bus.alive(keys.all_alive(RIG)):
            assert self.procs[node].poll() is None, self.log(node)
            assert time.monotonic() < deadline, f"{node} never came up:\n{self.log(node)}"
            time.sleep(0.1)

    def collect(self, node: str, output: str, schema: type[Message]) -> Collector:
        c = Collector()
        self.bus.subscribe(keys.stream(RIG, node, output), schema, c)
        return c

    def log(self, name: str) -> str:
        path = self.run_dir / f"{name}.log"
        return path.read_text() if path.exists() else ""

    def alive(self, name: str) -> bool:
        return self.procs[name].poll() is None

    def close(self) -> None:
        for proc in reversed(list(self.procs.values())):
            interrupt(proc, 10)
        self.bus.close()
