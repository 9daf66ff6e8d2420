"""Graphs are data: one YAML per graph (`umi3d/graphs/*.yaml`) wires services together.

    nodes:
      lio: {service: lio, inputs: {cloud: lidar/cloud}, config: {...}, sim: {...}}
    twins:                       # only with --sim: simulated devices, started before the nodes
      lidar: {module: services.lidar.twin, args: [--lidar-ip, 127.0.0.2]}

Settings and twin arguments may use {run_dir}, {router}, and with --sim {sim_dir}, {scenario}, {seed},
{t0_ns}.
Ports and their schemas come from each service's `PORTS` (its `__main__.py`), so the file only wires and
`check()` verifies it before anything starts. The launcher (`umi3d up`) and `compose.yaml` are both
derived from these files.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from functools import cache
from pathlib import Path
from types import ModuleType
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

GRAPH_DIR = Path(__file__).resolve().parent.parent / "graphs"


class NodeSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")

    service: str
    inputs: dict[str, str] = Field(default_factory=dict, description="port -> node/output")
    config: dict[str, Any] = Field(default_factory=dict, description="settings, always")
    sim: dict[str, Any] = Field(default_factory=dict, description="settings merged on top with --sim")
    real: dict[str, Any] = Field(default_factory=dict, description="settings merged on top without --sim")
    only: str | None = Field(None, pattern="^(sim|real)$", description="run only in this mode")
    compose: dict[str, Any] = Field(default_factory=dict, description="extra compose keys (devices, ...)")
    nice: int = Field(0, ge=0, le=19, description="niceness under `umi3d up` (heavy compute yields)")
    realtime: int = Field(0, ge=0, le=99, description="SCHED_FIFO priority under `umi3d up`; 0 = normal")


class TwinSpec(BaseModel):
    """A simulated device process. Every twin takes --scenario --seed --t0-ns --run-dir plus `args`."""

    model_config = ConfigDict(extra="forbid")

    module: str
    args: list[str] = Field(default_factory=list)
    ends_run: bool = Field(False, description="the run is complete when this twin exits with status 0")
    nice: int = Field(0, ge=0, le=19, description="scheduling niceness (an observer yields to the rig)")
    realtime: int = Field(0, ge=0, le=99, description="SCHED_FIFO priority under `umi3d up`; 0 = normal")


class Graph(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: str = ""
    description: str = ""
    rig: str = "wrist"
    config: dict[str, Any] = Field(default_factory=dict, description="settings of every node, always")
    sim: dict[str, Any] = Field(default_factory=dict, description="settings of every node with --sim")
    sim_setup: str | None = Field(
        None, description="module:function(scenario, seed, sim_dir) run before the twins start"
    )
    nodes: dict[str, NodeSpec]
    twins: dict[str, TwinSpec] = Field(default_factory=dict)

    def active_nodes(self, sim: bool) -> dict[str, NodeSpec]:
        mode = "sim" if sim else "real"
        return {nid: n for nid, n in self.nodes.items() if n.only in (None, mode)}

    def node_settings(self, node_id: str, sim: bool) -> dict[str, Any]:
        """The node's settings from the graph (without launcher-provided bus and sim run)."""
        spec = self.nodes[node_id]
        settings = _merge(dict(self.config), self.sim) if sim else dict(self.config)
        settings = _merge(_merge(settings, spec.config), spec.sim if sim else spec.real)
        settings.update({"node": node_id, "rig": self.rig})
        if spec.inputs:
            settings["inputs"] = dict(spec.inputs)
        return settings


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def graph_names() -> list[str]:
    return sorted(p.stem for p in GRAPH_DIR.glob("*.yaml"))


def load_graph(name_or_path: str) -> Graph:
    path = Path(name_or_path)
    if not path.suffix:
        path = GRAPH_DIR / f"{name_or_path}.yaml"
    if not path.exists():
        raise SystemExit(f"umi3d: no graph {name_or_path!r}; graphs: {', '.join(graph_names())}")
    try:
        graph = Graph.model_validate(yaml.safe_load(path.read_text()))
    except ValidationError as e:
        raise SystemExit(f"{path}: invalid graph:\n{e}") from None
    return graph.model_copy(update={"name": graph.name or path.stem})


@cache
def service_entry(service: str) -> ModuleType:
    """The service's `__main__` module (declares PORTS and CONFIG; heavy imports stay inside run())."""
    return importlib.import_module(f"services.{service}.__main__")


def service_config(service: str) -> type | None:
    """The service's settings class: `CONFIG` in its `__main__`, else the one ServiceConfig subclass
    defined in `services/<service>/config.py`."""
    config_cls = getattr(service_entry(service), "CONFIG", None)
    if config_cls is not None:
        return config_cls
    from umi3d.runtime.service import ServiceConfig

    try:
        module = importlib.import_module(f"services.{service}.config")
    except ImportError:
        return None
    found = [
        v
        for v in vars(module).values()
        if isinstance(v, type) and issubclass(v, ServiceConfig) and v.__module__ == module.__name__
    ]
    return found[0] if len(found) == 1 else None


def check(graph: Graph, sim: bool = True) -> list[str]:
    """Every problem with the wiring and settings, each naming both ends. Empty means the graph is good."""
    problems: list[str] = []
    nodes = graph.active_nodes(sim)
    ports = {}
    for nid, spec in nodes.items():
        try:
            ports[nid] = service_entry(spec.service).PORTS
        except (ImportError, AttributeError) as e:
            problems.append(f"node {nid}: service {spec.service!r} is not available ({e})")
    for nid, spec in nodes.items():
        if nid not in ports:
            continue
        declared = ports[nid].inputs
        for port in spec.inputs:
            if port not in declared:
                problems.append(
                    f"node {nid}: service {spec.service} has no input {port!r} "
                    f"(inputs: {', '.join(sorted(declared)) or 'none'})"
                )
        for port, inp in declared.items():
            wire = spec.inputs.get(port, inp.default)
            src, _, out = wire.partition("/")
            if "*" in wire:
                continue
            if src not in nodes:
                if port in spec.inputs or not inp.optional:
                    problems.append(f"node {nid} input {port} reads {wire}, but there is no node {src!r}")
                continue
            if src not in ports:
                continue
            outputs = ports[src].outputs
            if out not in outputs:
                problems.append(
                    f"node {nid} input {port} reads {wire}, but {src} ({nodes[src].service}) "
                    f"has no output {out!r} (outputs: {', '.join(sorted(outputs))})"
                )
            elif inp.schema is not None and outputs[out] is not inp.schema:
                problems.append(
                    f"node {nid} input {port} expects {inp.schema.schema_id()}, "
                    f"but {wire} publishes {outputs[out].schema_id()}"
                )
        problems += _check_settings(graph, nid, sim)
    if sim and graph.sim_setup:
        module, _, func = graph.sim_setup.partition(":")
        try:
            getattr(importlib.import_module(module), func)
        except (ImportError, AttributeError) as e:
            problems.append(f"sim_setup {graph.sim_setup} is not available ({e})")
    for tid, twin in graph.twins.items():
        if importlib.util.find_spec(twin.module.rsplit(".", 1)[0]) is None:
            problems.append(f"twin {tid}: module {twin.module} not found")
    return problems


def _check_settings(graph: Graph, nid: str, sim: bool) -> list[str]:
    spec = graph.nodes[nid]
    config_cls = service_config(spec.service)
    if config_cls is None:
        return [f"node {nid}: service {spec.service} has no settings class (CONFIG in __main__ or config.py)"]
    settings = graph.node_settings(nid, sim)
    if sim:
        settings["sim"] = {"scenario": "check"}
    try:
        config_cls(**settings)
    except ValidationError as e:
        return [
            f"node {nid}: invalid settings for {spec.service}: {err['loc']}: {err['msg']}"
            for err in e.errors()
        ]
    return []


def mermaid(graph: Graph, sim: bool = True) -> str:
    """A Mermaid flowchart of nodes and streams (for the README)."""
    lines = ["flowchart LR"]
    nodes = graph.active_nodes(sim)
    if sim:
        for tid in graph.twins:
            lines.append(f"  twin_{tid}[/{tid} twin/]")
    for nid, spec in nodes.items():
        lines.append(f"  {nid}[{nid}]")
        for port, inp in service_entry(spec.service).PORTS.inputs.items():
            wire = spec.inputs.get(port, inp.default)
            src, _, out = wire.partition("/")
            if src in nodes:
                lines.append(f"  {src} -->|{out}| {nid}")
            elif src == "*":
                lines.append(f"  all(((all streams))) -.-> {nid}")
    return "\n".join(dict.fromkeys(lines))


def main(argv: list[str]) -> int:
    verb = argv[0] if argv else "list"
    names = argv[1:] or graph_names()
    sim = "--real" not in argv
    names = [n for n in names if not n.startswith("--")]
    if verb == "list":
        for name in graph_names():
            print(f"{name:10s} {load_graph(name).description}")
        return 0
    if verb == "check":
        bad = 0
        for name in names:
            problems = check(load_graph(name), sim)
            for p in problems:
                print(f"{name}: {p}", file=sys.stderr)
            print(f"{name}: {'ok' if not problems else f'{len(problems)} problem(s)'}")
            bad += len(problems)
        return 1 if bad else 0
    if verb == "mermaid":
        for name in names:
            print(mermaid(load_graph(name), sim))
        return 0
    if verb == "show":
        for name in names:
            print(yaml.safe_dump(load_graph(name).model_dump(mode="json"), sort_keys=False))
        return 0
    if verb == "compose":
        from umi3d.runtime.compose import compose_yaml

        sys.stdout.write(compose_yaml())
        return 0
    print("usage: umi3d graph list|check|show|mermaid|compose [GRAPH...] [--real]", file=sys.stderr)
    return 2
