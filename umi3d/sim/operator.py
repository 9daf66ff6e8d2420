"""The simulated operator: presses the recorder's start/stop button at the scenario's episode bounds.

A twin like the others (`umi3d up collect --sim` starts it), except that its far end is the person, not a
device: it reads the scenario's episodes (gripper-calibration first, then the demos), waits for each
bound on the rig clock the STM32 twin publishes (`RUN_DIR/rig_clock.json`), and sends the same
EpisodeEvent commands `umi3d record start|stop` sends, over the bus, each stamped with the exact rig time
of its bound (`header.stamp_ns`; the CLI sends 0 and the recorder stamps it on receipt). The recorder
cuts episodes by those rig times, so a command that arrives late, or streams that lag, still give
episodes exactly the scripted interval.
"""

from __future__ import annotations

import json
import logging
import threading
import time

from schemas import EpisodeEvent, Header
from umi3d.runtime import keys
from umi3d.runtime.bus import Bus, BusConfig
from umi3d.sim.actor import actor_parser, start_actor

log = logging.getLogger("umi3d.sim.operator")
GRIPPER_CALIBRATION = "gripper_calibration"  # the recorder's tag for gripper-range episodes
# Start each episode a little after its scripted start and stop a little before its end: a person
# presses the button while holding still, and the static start of each demo must be in the recording.
MARGIN_S = 0.2
# A start sent late (a busy machine) still carries its exact rig time, and lagging streams fill in, but
# the on-time streams' messages that reached the recorder before the command are missed: beyond this,
# skip the episode rather than record one without its static start.
LATE_START_S = 0.5


def episode_plan(scenario: str, seed: int, rig_t0_ns: int) -> list[tuple[int, int, list[str]]]:
    """(start_rig_ns, stop_rig_ns, tags) of every episode of the scenario."""
    from umi3d.sim import load_scenario

    world = load_scenario(scenario, seed, start_ns=rig_t0_ns)
    plan = []
    for episode in world.truth.episodes:
        start, end = world.episode_bounds_ns(episode)
        tags = list(episode.tags)
        if episode.kind == GRIPPER_CALIBRATION and GRIPPER_CALIBRATION not in tags:
            tags.append(GRIPPER_CALIBRATION)
        margin = int(MARGIN_S * 1e9)
        plan.append((start + margin, end - margin, tags))
    return plan


def send(bus: Bus, rig: str, node: str, kind: str, rig_ns: int, tags: list[str], note: str) -> None:
    event = EpisodeEvent(
        header=Header(stamp_ns=rig_ns, source="sim-operator"),
        kind=kind,  # type: ignore[arg-type]
        tags=tags,
        note=note,
    )
    try:
        bus.request(keys.command(rig, node, "episode"), event, EpisodeEvent, timeout_s=5.0)
        log.info("%s at rig %d: %s", kind, rig_ns, " ".join(tags) or "(no tags)")
    except (TimeoutError, RuntimeError) as e:
        log.warning("recorder did not take '%s': %s", kind, e)


def main(argv: list[str] | None = None) -> int:
    parser = actor_parser("python -m umi3d.sim.operator", __doc__ or "")
    parser.add_argument("--recorder", default="recorder", help="node id of the recorder")
    parser.add_argument(
        "--close-timeout-s",
        type=float,
        default=120.0,
        help="after the last stop, wait at most this long for episodes to close",
    )
    args = parser.parse_args(argv)
    stop, clock = start_actor(args.run_dir)
    if clock is None:
        return 0 if stop.is_set() else 1
    plan = episode_plan(args.scenario, args.seed, clock.rig_t0_ns)
    log.info("%d episodes to record", len(plan))
    with Bus(BusConfig(connect=[args.router], listen=[])) as bus:
        for index, (start, end, tags) in enumerate(plan):
            for rig_ns, kind in ((start, "start"), (end, "stop")):
                wait_s = (clock.host_from_rig(rig_ns) - time.time_ns()) / 1e9
                if wait_s < -LATE_START_S and kind == "start":
                    log.warning("episode %d started %.1f s ago: skipping it", index, -wait_s)
                    break
                if stop.wait(max(wait_s, 0.0)):
                    return 0
                send(bus, args.rig, args.recorder, kind, rig_ns, tags, f"sim episode {index}")
        # The session is over once the recorder has closed every episode (lagging streams caught up);
        # exiting then ends `umi3d up` for this twin is marked ends_run in the graph.
        wait_until_closed(bus, args.rig, args.recorder, stop, args.close_timeout_s)
    return 0


def wait_until_closed(bus: Bus, rig: str, node: str, stop: threading.Event, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    status_request = EpisodeEvent(header=Header(stamp_ns=0, source="sim-operator"), kind="status")
    while not stop.is_set() and time.monotonic() < deadline:
        try:
            reply = bus.request(
                keys.command(rig, node, "episode"), status_request, EpisodeEvent, timeout_s=5.0
            )
            status = json.loads(reply.note)
        except (TimeoutError, RuntimeError, ValueError) as e:
            log.warning("no recorder status: %s", e)
            status = {"closing": [None]}
        if not status.get("closing"):
            log.info("all episodes closed: session complete")
            return
        stop.wait(1.0)
    if not stop.is_set():
        log.warning("episodes still closing after %.0f s; ending anyway", timeout_s)


if __name__ == "__main__":
    raise SystemExit(main())
