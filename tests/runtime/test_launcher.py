"""`umi3d up` on a real two-process graph: clean runs, a dying node, Ctrl-C, bad settings."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

GRAPH = str(Path(__file__).with_name("graphs") / "pingpong.yaml")


def up(*args: str, timeout: float = 90) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "umi3d", "up", GRAPH, *args], capture_output=True, text=True, timeout=timeout
    )


def test_graph_runs_for_its_duration_and_nodes_talk(tmp_path: Path) -> None:
    result = up("--duration", "2", "--out", str(tmp_path))
    assert result.returncode == 0, result.stdout + result.stderr
    assert "all 2 nodes alive" in result.stdout
    assert re.search(r"^\s+ping \| .*running", result.stdout, re.M), "log lines carry the node prefix"
    for node in ("ping", "pong"):
        log = (tmp_path / "logs" / f"{node}.log").read_text()
        sent, received = map(int, re.search(r"sent (\d+) ticks, received (\d+)", log).groups())
        assert sent >= 10 and received >= 10, log
        assert (tmp_path / "config" / f"{node}.yaml").exists()


def test_a_dying_node_stops_the_graph_and_is_named(tmp_path: Path) -> None:
    result = up("--duration", "30", "--out", str(tmp_path), "--set", "ping.fail_after=5")
    assert result.returncode == 1
    assert "FAILED: ping exited with status 1" in result.stdout
    assert "pong" in result.stdout and "stopped" in (tmp_path / "logs" / "pong.log").read_text()


def test_ctrl_c_stops_everything_cleanly(tmp_path: Path) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "umi3d", "up", GRAPH, "--out", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    deadline = time.monotonic() + 60
    lines = []
    for line in proc.stdout:  # type: ignore[union-attr]
        lines.append(line)
        if "nodes alive" in line or time.monotonic() > deadline:
            break
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    out = "".join(lines) + proc.stdout.read()  # type: ignore[union-attr]
    assert proc.wait(30) == 0, out
    assert "stopped cleanly" in out


def test_bad_setting_fails_before_starting_anything(tmp_path: Path) -> None:
    result = up("--out", str(tmp_path), "--set", "ping.period_s=-1")
    assert result.returncode == 2
    assert "node ping: period_s: Input should be greater than 0" in result.stderr
    assert not (tmp_path / "logs").exists()


def test_unknown_node_in_override(tmp_path: Path) -> None:
    result = up("--out", str(tmp_path), "--set", "nosuch.x=1")
    assert result.returncode != 0 and "nosuch" in result.stderr


def test_nodes_get_their_niceness_and_real_time_scheduling(tmp_path: Path) -> None:
    """A graph's `nice` and `realtime` reach the child before it runs (its threads inherit them)."""
    import os

    from umi3d.runtime.graph import load_graph
    from umi3d.runtime.launcher import Launcher, RunPlan

    (tmp_path / "logs").mkdir()
    launcher = Launcher(RunPlan(load_graph(GRAPH), tmp_path, "tcp/127.0.0.1:7447", None))
    probe = "import os; print(os.nice(0), os.sched_getscheduler(0) == os.SCHED_FIFO)"
    launcher._spawn("plain", "node", [sys.executable, "-c", probe])
    launcher._spawn("niced", "node", [sys.executable, "-c", probe], nice=7)
    launcher._spawn("rt", "node", [sys.executable, "-c", probe], realtime=10)
    for child in launcher.children:
        child.proc.wait(timeout=30)
        child.log_thread.join(timeout=5)
    base = os.nice(0)
    read = {c.name: (tmp_path / "logs" / f"{c.name}.log").read_text().split() for c in launcher.children}
    assert read["plain"] == [str(base), "False"]
    assert read["niced"] == [str(min(19, base + 7)), "False"]
    # SCHED_FIFO needs root or CAP_SYS_NICE; without it the child still runs, at normal priority.
    try_rt = "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))"
    privileged = subprocess.run([sys.executable, "-c", try_rt], capture_output=True).returncode == 0
    assert read["rt"] == [str(base), str(privileged)]
