"""`umi3d up GRAPH [--sim SCENARIO] [--duration S] [--out DIR]`: run a graph as local processes.

The launcher is the bus router (a zenoh session in router mode on a free loopback port). It starts the
twins (with --sim), then every node as `python -m services.<service> --config <resolved YAML>`, prefixes
their log lines, waits until every node's liveliness token is up, and stops everything on Ctrl-C, after
--duration, or as soon as one process dies (exit status 1, naming it).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import importlib
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import yaml
from pydantic import ValidationError

from umi3d.runtime import keys
from umi3d.runtime.bus import Bus, BusConfig
from umi3d.runtime.graph import Graph, _merge, check, load_graph, service_config

STOP_GRACE_S = 8.0
COLORS = [31, 32, 33, 34, 35, 36, 91, 92, 93, 94, 95, 96]


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Child:
    name: str
    kind: str  # "node" or "twin"
    proc: subprocess.Popen[str]
    log_thread: threading.Thread
    expected_exit: bool = False
    ends_run: bool = False


@dataclass
class RunPlan:
    """Everything `up` starts, resolved: the command line and settings file of every process."""

    graph: Graph
    run_dir: Path
    router: str
    sim: dict[str, str] | None
    node_settings: dict[str, dict[str, Any]] = field(default_factory=dict)
    twin_commands: dict[str, list[str]] = field(default_factory=dict)


def parse_overrides(items: list[str]) -> dict[str, dict[str, Any]]:
    """`--set lidar.min_range_m=0.3` → {"lidar": {"min_range_m": 0.3}} (values parsed as YAML)."""
    out: dict[str, dict[str, Any]] = {}
    for item in items:
        path, sep, value = item.partition("=")
        node, dot, dotted = path.partition(".")
        if not sep or not dot:
            raise SystemExit(f"--set {item!r}: write NODE.FIELD=VALUE")
        nested: Any = yaml.safe_load(value)
        for part in reversed(dotted.split(".")):
            nested = {part: nested}
        out[node] = _merge(out.get(node, {}), nested)
    return out


def _substitute(value: Any, context: dict[str, str]) -> Any:
    if isinstance(value, str):
        return value.format(**context) if "{" in value else value
    if isinstance(value, dict):
        return {k: _substitute(v, context) for k, v in value.items()}
    if isinstance(value, list):
        return [_substitute(v, context) for v in value]
    return value


def make_plan(
    graph: Graph,
    run_dir: Path,
    router: str,
    scenario: str | None,
    seed: int,
    lead_s: float,
    overrides: dict[str, dict[str, Any]],
) -> RunPlan:
    sim = None
    if scenario is not None:
        sim = {
            "scenario": scenario,
            "seed": str(seed),
            "t0_ns": str(time.time_ns() + int(lead_s * 1e9)),
            "run_dir": str(run_dir / "sim"),
        }
    # Placeholders in graph settings and twin args: {run_dir} {router}, with --sim also {sim_dir}
    # {scenario} {seed} {t0_ns}.
    context = {"run_dir": str(run_dir), "router": router}
    if sim is not None:
        context.update(sim_dir=sim["run_dir"], scenario=sim["scenario"], seed=sim["seed"], t0_ns=sim["t0_ns"])
    plan = RunPlan(graph, run_dir, router, sim)
    for nid in graph.active_nodes(sim is not None):
        settings = graph.node_settings(nid, sim is not None)
        settings = _merge(settings, overrides.get(nid, {}))
        settings = _merge(settings, {"bus": {"connect": [router]}})
        if sim is not None:
            settings["sim"] = sim
        plan.node_settings[nid] = _substitute(settings, context)
    unknown = set(overrides) - set(plan.node_settings)
    if unknown:
        raise SystemExit(f"--set names nodes not in graph {graph.name}: {', '.join(sorted(unknown))}")
    if sim is not None:
        for tid, twin in graph.twins.items():
            plan.twin_commands[tid] = [
                sys.executable,
                "-m",
                twin.module,
                "--scenario",
                sim["scenario"],
                "--seed",
                str(seed),
                "--t0-ns",
                str(sim["t0_ns"]),
                "--run-dir",
                sim["run_dir"],
                *(_substitute(a, context) for a in twin.args),
            ]
    return plan


class Launcher:
    def __init__(self, plan: RunPlan):
        self.plan = plan
        self.children: list[Child] = []
        self.stop = threading.Event()
        self.died: tuple[str, int] | None = None
        self.finished: str | None = None  # the ends_run twin that completed the run
        self._print_lock = threading.Lock()

    # -- processes ----------------------------------------------------------------------------------------

    def _spawn(self, name: str, kind: str, cmd: list[str], nice: int = 0, realtime: int = 0) -> None:
        log_path = self.plan.run_dir / "logs" / f"{name}.log"
        env = dict(os.environ, PYTHONUNBUFFERED="1", RERUN_ANALYTICS="false")
        proc = subprocess.Popen(
            cmd,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
            start_new_session=True,
            preexec_fn=functools.partial(_schedule, nice, realtime) if nice or realtime else None,
        )
        if realtime and os.sched_getscheduler(proc.pid) != os.SCHED_FIFO:
            self.say(f"{name}: no real-time scheduling (needs root or CAP_SYS_NICE): normal priority")
        color = COLORS[len(self.children) % len(COLORS)]
        thread = threading.Thread(target=self._pump, args=(name, proc.stdout, log_path, color), daemon=True)
        thread.start()
        self.children.append(Child(name, kind, proc, thread))

    def _pump(self, name: str, stream: IO[str] | None, log_path: Path, color: int) -> None:
        tty = sys.stdout.isatty()
        prefix = f"\033[{color}m{name:>9} |\033[0m " if tty else f"{name:>9} | "
        with log_path.open("a") as log:
            for line in stream or ():
                log.write(line)
                log.flush()
                with self._print_lock:
                    sys.stdout.write(prefix + line)
                    sys.stdout.flush()

    def say(self, text: str) -> None:
        with self._print_lock:
            print(f"{'up':>9} | {text}", flush=True)

    def start(self) -> None:
        (self.plan.run_dir / "logs").mkdir(parents=True, exist_ok=True)
        (self.plan.run_dir / "config").mkdir(parents=True, exist_ok=True)
        if self.plan.sim is not None:
            sim_dir = Path(self.plan.sim["run_dir"])
            sim_dir.mkdir(parents=True, exist_ok=True)
            if self.plan.graph.sim_setup:
                module, _, func = self.plan.graph.sim_setup.partition(":")
                setup = getattr(importlib.import_module(module), func)
                setup(self.plan.sim["scenario"], int(self.plan.sim["seed"]), sim_dir)
        for tid, cmd in self.plan.twin_commands.items():
            twin = self.plan.graph.twins[tid]
            self._spawn(f"{tid}-twin", "twin", cmd, nice=twin.nice, realtime=twin.realtime)
            self.children[-1].ends_run = self.plan.graph.twins[tid].ends_run
        for nid, settings in self.plan.node_settings.items():
            config_path = self.plan.run_dir / "config" / f"{nid}.yaml"
            config_path.write_text(yaml.safe_dump(settings, sort_keys=False))
            node = self.plan.graph.nodes[nid]
            cmd = [sys.executable, "-m", f"services.{node.service}", "--config", str(config_path)]
            self._spawn(nid, "node", cmd, nice=node.nice, realtime=node.realtime)

    def poll(self) -> bool:
        """Notice a process that exited on its own; True (and stop set) if one did."""
        for child in self.children:
            code = child.proc.poll()
            if code is None or child.expected_exit:
                continue
            if child.ends_run and code == 0:
                child.expected_exit = True
                self.finished = child.name
            else:
                self.died = (child.name, code)
            self.stop.set()
            return True
        return False

    def watch(self) -> None:
        while not self.stop.wait(0.1):
            if self.poll():
                return

    def shutdown(self) -> None:
        # Nodes first (they flush recordings), then the twins that feed them.
        for kind in ("node", "twin"):
            group = [c for c in self.children if c.kind == kind and c.proc.poll() is None]
            for child in group:
                child.expected_exit = True
                _signal(child.proc, signal.SIGINT)
            deadline = time.monotonic() + STOP_GRACE_S
            for child in group:
                try:
                    child.proc.wait(max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    self.say(f"{child.name} did not stop within {STOP_GRACE_S:.0f} s: killing it")
                    _signal(child.proc, signal.SIGKILL)
                    child.proc.wait()
        for child in self.children:
            child.log_thread.join(timeout=2)


def _schedule(nice: int, realtime: int) -> None:
    """In the child before exec (its threads inherit it). A positive niceness needs no privilege: on a
    small host a policy's inference or a viewer takes what the control loop and the devices leave.
    SCHED_FIFO keeps a 200 Hz loop on time under load; without the privilege the child runs normally."""
    if nice:
        os.nice(nice)
    if realtime:
        with contextlib.suppress(PermissionError, OSError):
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(realtime))


def _signal(proc: subprocess.Popen[str], sig: int) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, sig)


def validate_settings(plan: RunPlan) -> list[str]:
    """Build every node's config before starting anything, so a typo fails fast and names the node."""
    problems = []
    for nid, settings in plan.node_settings.items():
        config_cls = service_config(plan.graph.nodes[nid].service)
        if config_cls is None:
            problems.append(f"node {nid}: service {plan.graph.nodes[nid].service} has no settings class")
            continue
        try:
            config_cls(**settings)
        except ValidationError as e:
            problems += [f"node {nid}: {'.'.join(map(str, err['loc']))}: {err['msg']}" for err in e.errors()]
    return problems


def wait_alive(bus: Bus, rig: str, nodes: list[str], launcher: Launcher, timeout_s: float) -> list[str]:
    """Block until every node's liveliness token exists; returns the ones still missing."""
    seen: set[str] = set()
    lock = threading.Lock()
    everyone = threading.Event()

    def on_alive(key: str, alive: bool) -> None:
        with lock:
            (seen.add if alive else seen.discard)(key.rsplit("/", 1)[-1])
            if all(n in seen for n in nodes):
                everyone.set()

    bus.on_alive(keys.all_alive(rig), on_alive)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not launcher.stop.is_set():
        if everyone.wait(0.1) or launcher.poll():
            break
    with lock:
        return [n for n in nodes if n not in seen]


def run_single_node(
    graph: Graph,
    node: str,
    sim: dict[str, Any] | None,
    router: str,
    overrides: dict[str, dict[str, Any]],
    run_dir: Path,
) -> int:
    """`umi3d up GRAPH --node NODE`: one node in the foreground (what each compose service runs)."""
    plan = make_plan(graph, run_dir, router, sim["scenario"] if sim else None, 0, 0.0, overrides)
    if node not in plan.node_settings:
        raise SystemExit(f"graph {graph.name} has no node {node!r} in this mode")
    config_path = run_dir / "config" / f"{node}.yaml"
    config_path.parent.mkdir(parents=True, exist_ok=True)
    config_path.write_text(yaml.safe_dump(plan.node_settings[node], sort_keys=False))
    spec = graph.nodes[node]
    _schedule(spec.nice, spec.realtime)
    os.execv(sys.executable, [sys.executable, "-m", f"services.{spec.service}", "--config", str(config_path)])
    return 0  # not reached


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(
        prog="umi3d up", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("graph", help="graph name (umi3d graph list) or a YAML path")
    parser.add_argument("--sim", metavar="SCENARIO", help="run against the simulated rig (umi3d sim list)")
    parser.add_argument("--seed", type=int, default=0, help="simulation seed")
    parser.add_argument("--duration", type=float, help="stop after this many seconds of running")
    parser.add_argument("--out", type=Path, help="run directory (default: runs/<graph>-<time>)")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NODE.FIELD=VALUE",
        help="override a node setting (repeatable)",
    )
    parser.add_argument("--ready-timeout", type=float, default=60.0, help="seconds to wait for all nodes")
    parser.add_argument(
        "--sim-lead", type=float, default=10.0, help="seconds between launch and the simulated world's t = 0"
    )
    parser.add_argument("--node", help="run only this node in the foreground (used by compose.yaml)")
    parser.add_argument(
        "--router",
        default="tcp/127.0.0.1:7447",
        help="router endpoint for --node (the launcher otherwise runs its own)",
    )
    args = parser.parse_args(argv)

    graph = load_graph(args.graph)
    overrides = parse_overrides(args.set)
    run_dir = (args.out or Path("runs") / f"{graph.name}-{time.strftime('%Y%m%d-%H%M%S')}").resolve()
    if args.node:
        sim = {"scenario": args.sim} if args.sim else None
        return run_single_node(graph, args.node, sim, args.router, overrides, run_dir)

    problems = check(graph, sim=args.sim is not None)
    if problems:
        for p in problems:
            print(f"umi3d up: {graph.name}: {p}", file=sys.stderr)
        return 2
    router_endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = Bus(BusConfig(mode="router", listen=[router_endpoint]))
    plan = make_plan(graph, run_dir, router_endpoint, args.sim, args.seed, args.sim_lead, overrides)
    problems = validate_settings(plan)
    if problems:
        router.close()
        for p in problems:
            print(f"umi3d up: {graph.name}: {p}", file=sys.stderr)
        return 2
    launcher = Launcher(plan)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: launcher.stop.set())
    mode = f"simulated rig, scenario {args.sim}" if args.sim else "real hardware"
    launcher.say(f"graph {graph.name} ({mode}); run directory {run_dir}; bus router {router_endpoint}")
    try:
        launcher.start()
        missing = wait_alive(router, graph.rig, list(plan.node_settings), launcher, args.ready_timeout)
        if launcher.died is None and missing and not launcher.stop.is_set():
            launcher.say(f"not alive after {args.ready_timeout:.0f} s: {', '.join(missing)}")
            launcher.died = (missing[0], -1)
        if launcher.died is None and not launcher.stop.is_set():
            launcher.say(
                f"all {len(plan.node_settings)} nodes alive"
                + (f"; running for {args.duration:g} s" if args.duration else "; Ctrl-C stops")
            )
            if args.duration:
                timer = threading.Timer(args.duration, launcher.stop.set)
                timer.daemon = True
                timer.start()
            launcher.watch()
    finally:
        launcher.stop.set()
        launcher.shutdown()
        router.close()
    if launcher.died is not None:
        name, code = launcher.died
        launcher.say(
            f"FAILED: {name} "
            + (f"exited with status {code}" if code >= 0 else "never came up")
            + f" (log: {run_dir / 'logs' / (name + '.log')})"
        )
        return 1
    failed = [c for c in launcher.children if c.kind == "node" and c.proc.returncode not in (0, -2)]
    if failed:
        launcher.say("FAILED on stop: " + ", ".join(f"{c.name} (status {c.proc.returncode})" for c in failed))
        return 1
    if launcher.finished:
        launcher.say(f"{launcher.finished} finished the session")
    launcher.say(f"stopped cleanly; run directory {run_dir}")
    return 0
