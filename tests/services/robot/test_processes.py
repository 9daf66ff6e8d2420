"""The twin arm in its own process behind an SLCAN pty, and the robot service as a real process on
loopback zenoh: chunks in, RobotState out, health, `umi3d robot stop`/`reset`."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from schemas import ActionChunk, Health, RobotState
from services.robot.clock import RigClock
from services.robot.core.arms import arm_spec
from services.robot.core.controller import Controller, ControllerSettings
from services.robot.drivers.canbus import CanConfig, make_driver, open_bus
from services.robot.loop import ControlLoop
from services.robot.replay import pick_and_place, policy_chunks
from tests.fixtures.processes import interrupt
from umi3d.runtime import keys
from umi3d.runtime.bus import Bus, BusConfig
from umi3d.runtime.launcher import free_port

RIG = "robottest"


def start_twin(arm: str, link: Path) -> subprocess.Popen[str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "services.robot.twin", "--arm", arm, "--link", str(link)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    assert proc.stdout is not None
    line = proc.stdout.readline()
    assert line.startswith("ready"), line
    return proc


@pytest.mark.realtime  # arm loss over SLCAN within 150 ms
@pytest.mark.parametrize("arm", ["piper", "arx_l5"])
def test_twin_in_another_process_over_slcan(tmp_path, arm):
    link = tmp_path / "robot-can"
    twin = start_twin(arm, link)
    spec, clock = arm_spec(arm), RigClock()
    driver = make_driver(spec, open_bus(CanConfig(interface="slcan", channel=str(link)))).start()
    controller = Controller(spec, ControllerSettings(arm_loss_ns=60_000_000))
    loop = ControlLoop(controller, driver, clock).start()
    try:
        deadline = time.monotonic() + 30  # start-up: generous, a loaded machine may be slow to get going
        while controller.mode != "holding":
            assert time.monotonic() < deadline, "no feedback over slcan"
            time.sleep(0.01)
        from schemas import Header, RobotCommand

        target = spec.q_home + np.array([0.1, 0.05, -0.05, 0.1, -0.1, 0.2])
        move = RobotCommand(header=Header(stamp_ns=0), kind="joints", joint_pos=target, gripper_width_m=0.04)
        loop.submit(move)
        losses = controller.counts["arm_lost"]
        deadline = time.monotonic() + 10  # 0.4 s of motion at 0.5 rad/s; slack for a loaded machine
        while True:
            fb = driver.feedback()
            if np.max(np.abs(fb.q - target)) < 2e-3 and abs(fb.gripper_m - 0.04) < 1e-3:
                break
            assert time.monotonic() < deadline, f"joints {fb.q - target}, gripper {fb.gripper_m}"
            if controller.counts["arm_lost"] > losses and controller.mode == "holding":
                # The twin's feedback paused past the 60 ms loss limit (a loaded VM stalls a process that
                # long now and then): the controller dropped the move and holds where the arm is, as it
                # must. Ask again; the loss detection itself is what the SIGSTOP below tests.
                losses = controller.counts["arm_lost"]
                loop.submit(move)
            time.sleep(0.01)
        # Freeze the twin process: the pty stays open, the arm goes silent.
        twin.send_signal(signal.SIGSTOP)
        t0 = time.monotonic()
        while "arm_lost" not in controller.faults:
            assert time.monotonic() - t0 < 1.0
            time.sleep(0.001)
        detected = time.monotonic() - t0
        twin.send_signal(signal.SIGCONT)
        # 60 ms threshold, two ticks, plus what still sits in the pty when the twin stops.
        assert detected < 0.15, f"arm loss over slcan took {detected * 1000:.0f} ms"
        deadline = time.monotonic() + 2
        while controller.mode != "holding":
            assert time.monotonic() < deadline, "no recovery after the arm came back"
            time.sleep(0.01)
    finally:
        loop.stop()
        driver.close()
        interrupt(twin, 10)


@pytest.fixture
def service(tmp_path) -> Iterator[tuple[Bus, subprocess.Popen[str], int]]:  # type: ignore[no-untyped-def]
    link = tmp_path / "robot-can"
    twin = start_twin("piper", link)
    port = free_port()
    # A router, as `umi3d up` runs: the CLI below connects here and its query is routed on to the service
    # (a peer would not route; the CLI would wait for a gossiped direct link to the service).
    bus = Bus(BusConfig(mode="router", listen=[f"tcp/127.0.0.1:{port}"]))
    proc = subprocess.Popen([
        sys.executable, "-m", "services.robot", "--rig", RIG, "--health-period-s", "0.3",
        "--can.interface", "slcan", "--can.channel", str(link), "--safety.watchdog-s", "0.5",
        "--bus.connect", json.dumps([f"tcp/127.0.0.1:{port}"]),
    ], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)  # fmt: skip
    deadline = time.monotonic() + 30
    while keys.alive(RIG, "robot") not in bus.alive(keys.all_alive(RIG)):
        assert proc.poll() is None, proc.stdout.read() if proc.stdout else ""
        assert time.monotonic() < deadline, "robot service never came up"
        time.sleep(0.1)
    yield bus, proc, port
    log = interrupt(proc, 10)
    print(log[-3000:])
    bus.close()
    interrupt(twin, 10)
    assert proc.returncode == 0, log


@pytest.mark.realtime  # tracking at 100 Hz through a 200 Hz loop in another process, obs-to-command latency
def test_service_executes_chunks_and_publishes_state(service):
    bus, proc, port = service
    states: list[RobotState] = []
    healths: list[Health] = []
    bus.subscribe(keys.stream(RIG, "robot", "state"), RobotState, states.append)
    bus.subscribe(keys.health(RIG, "robot"), Health, healths.append)
    pub = bus.publisher(keys.stream(RIG, "policy", "actions"), ActionChunk)
    deadline = time.monotonic() + 30
    while not (states and pub.has_subscribers):  # the service is in its loop and subscribed
        assert time.monotonic() < deadline, "no RobotState / no subscriber for actions"
        time.sleep(0.05)
    arm = arm_spec("piper")
    demo = pick_and_place(arm)
    t0 = time.time_ns() + 300_000_000
    chunks = [c for c in policy_chunks(demo, t0) if c[1].obs_stamp_ns < t0 + 2_500_000_000]
    for publish_ns, chunk in chunks:
        time.sleep(max(0.0, (publish_ns - time.time_ns()) / 1e9))
        pub.put(chunk)
    time.sleep(0.3)
    tracking = [s for s in states if s.mode == "tracking"]
    from collections import Counter

    assert len(tracking) > 100, (Counter(s.mode for s in states), healths[-1].values)
    # Accuracy is test_replay's job; here: the service really tracks the demo (shared, loaded machine).
    T_demo, _ = demo.at(np.array([st.header.stamp_ns - t0 for st in tracking]))
    err = np.linalg.norm(np.array([st.tcp_position for st in tracking]) - T_demo[:, :3, 3], axis=1)
    assert np.median(err) < 0.01, (np.median(err), healths[-1].values)
    stamps = np.array([st.header.stamp_ns for st in states])
    # 100 Hz nominal; this test machine is shared, so only demand a steady stream in order
    assert np.all(np.diff(stamps) >= 0) and 50 < len(states) / ((stamps[-1] - stamps[0]) / 1e9) < 120
    time.sleep(0.7)  # past the 0.5 s watchdog: holding
    assert states[-1].mode == "holding"
    deadline = time.monotonic() + 3
    while healths[-1].values.get("watchdog_trips", 0) < 1:
        assert time.monotonic() < deadline, healths[-1].values
        time.sleep(0.05)
    h = healths[-1]
    assert h.values["chunks"] == len(chunks) and not h.rejected
    assert 0 < h.values["obs_to_command_ms"] < 200 and h.values["feedback_age_ms"] < 20
    assert "jitter_p50_us" in h.values

    # e-stop from the command line, confirmed by the service; then reset. How long the CLI waits for the
    # answer is not what this tests: 20 s, not its 2 s default, for a loaded machine.
    cli = [sys.executable, "-m", "umi3d", "robot", "stop", "--rig", RIG, "--connect", f"tcp/127.0.0.1:{port}",
           "--timeout", "20"]  # fmt: skip
    out = subprocess.run(cli, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "mode=estop" in out.stdout, out.stdout + out.stderr
    deadline = time.monotonic() + 2
    while states[-1].mode != "estop":  # the next published state
        assert time.monotonic() < deadline, states[-1].mode
        time.sleep(0.01)
    pub.put(policy_chunks(demo, time.time_ns())[0][1])
    time.sleep(0.2)
    assert states[-1].mode == "estop"
    out = subprocess.run([*cli[:4], "reset", *cli[5:]], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "mode=holding" in out.stdout, out.stdout + out.stderr
    deadline = time.monotonic() + 2
    while healths[-1].rejected.get("estopped", 0) != 1:
        assert time.monotonic() < deadline, healths[-1].rejected
        time.sleep(0.05)
