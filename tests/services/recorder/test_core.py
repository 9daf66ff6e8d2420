"""The recorder's logic without the bus: commands, routing by rig time, lingering, the guard, the inbox."""

from __future__ import annotations

import json
from pathlib import Path

from schemas import EpisodeEvent, GripperWidth, Header, Health, Imu, TimeSync
from services.recorder import EpisodeReader, check_episode
from services.recorder.core import Recorder
from services.recorder.episode import CAUGHT_UP, CUT_SHORT, TIMEOUT
from services.recorder.inbox import Inbox
from services.recorder.session import SessionWriter, load_manifest
from services.recorder.timing import FROM_COMMAND, FROM_HOST_CLOCK, FROM_RIG_CLOCK, Bound, EpisodeClock
from umi3d.runtime.rigclock import RigClock

MS = 1_000_000


def imu(k: int, period_ms: int = 5) -> Imu:
    return Imu(header=Header(stamp_ns=10**9 + k * period_ms * MS, seq=k), gyro=(0, 0, 0), acc=(0, 0, 9.8))


def width(k: int) -> GripperWidth:
    return GripperWidth(header=Header(stamp_ns=10**9 + k * 50 * MS, seq=k), width_m=0.05)


def event(kind: str, *tags: str, stamp_ns: int = 0) -> EpisodeEvent:
    return EpisodeEvent(header=Header(stamp_ns=stamp_ns), kind=kind, tags=list(tags))  # type: ignore[arg-type]


def at_ms(ms: int) -> Bound:
    return Bound(10**9 + ms * MS, FROM_COMMAND)


class Clock:
    now_s = 0.0

    def __call__(self) -> float:
        return self.now_s


def stamps(path: Path, stream: str) -> list[int]:
    with EpisodeReader(path) as ep:
        return [r.log_time_ns for r in ep.records([stream])] if stream in ep.streams else []


def test_commands_exclusion_and_status(tmp_path: Path) -> None:
    rec = Recorder(SessionWriter(tmp_path / "s"), min_free_bytes=0, exclude=["viewer/*"])
    rec.write("lidar/imu", imu(0), 0)  # not recording: not written, counted as outside
    assert rec.command(event("start", "a", stamp_ns=imu(1).header.stamp_ns))["recording"]
    assert rec.command(event("start"))["error"].startswith("already recording")
    for k in range(1, 11):
        if rec.wants("lidar/imu"):
            rec.write("lidar/imu", imu(k), 0)
        rec.tick()
    assert not rec.wants("viewer/anything")
    status = rec.command(event("status"))
    assert status["episode"]["streams"]["lidar/imu"] == {"count": 10, "gaps": 0}
    assert status["outside_episode"] == 1
    assert not rec.command(event("discard"))["recording"]
    entry = load_manifest(tmp_path / "s").episodes[0]
    assert entry.stop_reason == "discarded" and entry.stream_ends == {"lidar/imu": CUT_SHORT}
    assert rec.command(event("stop"))["error"] == "not recording"


def test_messages_go_to_the_episode_their_stamp_is_in_whatever_their_arrival(tmp_path: Path) -> None:
    """Gripper on time, IMU 300 ms late: the end of episode 0's IMU arrives while episode 1 records, the
    two episodes are open at once, and each gets exactly the stamps of its interval."""
    clock = Clock()
    rec = Recorder(SessionWriter(tmp_path / "s"), min_free_bytes=0, monotonic=clock)
    bounds = {0: (400, 900), 1: (1000, 1600)}  # ms after 1 s, rig time
    commands = {400: "start", 900: "stop", 1000: "start", 1600: "stop"}
    for ms in range(0, 2500, 5):  # host time = rig time here
        clock.now_s = ms / 1000
        if ms in commands:
            status = rec.start(bound=at_ms(ms)) if commands[ms] == "start" else rec.stop(at_ms(ms))
            assert not status["error"]
        if ms % 50 == 0:
            rec.write("gripper/width", width(ms // 50), 0)
        if ms >= 300:
            rec.write("lidar/imu", imu((ms - 300) // 5), 0)
        if ms == 1100:  # episode 0 waits for the IMU while episode 1 records
            assert [(ep.index, ep.closing, ep.pending) for ep in rec.open] == [
                (0, True, ["lidar/imu"]),
                (1, False, []),
            ]
        rec.tick()
    assert not rec.open  # both caught up
    manifest = load_manifest(tmp_path / "s")
    for index, (a, b) in bounds.items():
        entry = manifest.episode(index)
        path = tmp_path / "s" / entry.file
        lo, hi = 10**9 + a * MS, 10**9 + b * MS
        assert (entry.start_ns, entry.stop_ns) == (lo, hi)
        assert stamps(path, "lidar/imu") == list(range(lo, hi, 5 * MS))
        assert stamps(path, "gripper/width") == list(range(lo, hi, 50 * MS))
        assert entry.stream_ends == {"gripper/width": CAUGHT_UP, "lidar/imu": CAUGHT_UP}
        assert entry.status == "complete" and entry.streams["lidar/imu"].gaps == 0
        assert check_episode(path).ok
    # Everything else was stamped outside both episodes: not recorded, counted apart (not as drops).
    assert rec.outside["lidar/imu"] == (2500 - 300) // 5 - (900 - 400) // 5 - (1600 - 1000) // 5
    assert rec.outside["gripper/width"] == 2500 // 50 - (900 - 400) // 50 - (1600 - 1000) // 50
    assert not rec.late


def test_held_messages_are_decided_by_the_commands_they_overtook(tmp_path: Path) -> None:
    """Commands stamped at press time arrive 20 ms later than the IMU stamped just after them: with the
    hold, the IMU stamped past the stop stays out and the IMU stamped past the start goes in; without it,
    the race puts the first into the episode and the second outside."""
    for hold_s, inside in ((0.1, True), (0.0, False)):
        clock = Clock()
        rec = Recorder(
            SessionWriter(tmp_path / f"s{hold_s}"), min_free_bytes=0, monotonic=clock, hold_s=hold_s
        )
        for ms in range(0, 1000, 5):  # IMU k stamped at 1 s + 5k ms, received at once (host = rig time)
            clock.now_s = ms / 1000
            if ms == 220:  # the start pressed at 200 ms arrives now
                assert not rec.start(bound=at_ms(200))["error"]
            if ms == 620:  # the stop pressed at 600 ms arrives now
                assert not rec.stop(at_ms(600))["error"]
            rec.write("lidar/imu", imu(ms // 5), 0)
            rec.tick()
        clock.now_s = 2.0
        rec.tick()
        rec.shutdown()
        path = tmp_path / f"s{hold_s}" / load_manifest(tmp_path / f"s{hold_s}").episode(0).file
        got = stamps(path, "lidar/imu")
        expected = list(range(10**9 + 200 * MS, 10**9 + 600 * MS, 5 * MS))
        assert (got == expected) is inside
        assert (not check_episode(path).problems) is inside  # without: messages stamped outside the interval
        if not inside:
            assert (
                got[0] > expected[0] and got[-1] > expected[-1]
            )  # lost its first 20 ms, kept 20 ms too many


def test_a_stream_expected_to_start_late_is_waited_for(tmp_path: Path) -> None:
    clock = Clock()
    rec = Recorder(SessionWriter(tmp_path / "s"), min_free_bytes=0, wait_for=["lidar/imu"], monotonic=clock)
    rec.start(bound=at_ms(0))
    rec.write("gripper/width", width(0), 0)
    rec.stop(at_ms(20))
    rec.write("gripper/width", width(1), 0)
    assert [ep.pending for ep in rec.open] == [["lidar/imu"]]  # no IMU yet, but it was expected
    for k in range(6):  # its first messages arrive after the stop
        rec.write("lidar/imu", imu(k), 0)
    entry = load_manifest(tmp_path / "s").episodes[0]
    assert entry.streams["lidar/imu"].count == 4 and entry.stream_ends["lidar/imu"] == CAUGHT_UP


def test_a_stream_that_never_catches_up_is_closed_by_the_linger_timeout(tmp_path: Path) -> None:
    clock = Clock()
    rec = Recorder(SessionWriter(tmp_path / "s"), min_free_bytes=0, linger_s=5.0, monotonic=clock)
    rec.start(bound=at_ms(0))
    for k in range(20):  # the IMU dies at 100 ms; the gripper goes on
        rec.write("lidar/imu", imu(k), 0)
    rec.stop(at_ms(500))
    for k in range(12):
        rec.write("gripper/width", width(k), 0)  # stamp 550 ms: the gripper has caught up
    clock.now_s = 4.9
    rec.tick()
    assert [ep.pending for ep in rec.open] == [["lidar/imu"]]
    assert rec.status()["closing"][0]["pending"] == ["lidar/imu"]
    clock.now_s = 5.0
    rec.tick()
    assert not rec.open
    entry = load_manifest(tmp_path / "s").episodes[0]
    assert entry.stream_ends == {"gripper/width": CAUGHT_UP, "lidar/imu": TIMEOUT}
    assert entry.streams["lidar/imu"].count == 20 and entry.streams["gripper/width"].count == 10
    rec.write("lidar/imu", imu(30), 0)  # stamped inside the closed episode: late, not recorded
    assert rec.late["lidar/imu"] == 1
    report = check_episode(tmp_path / "s" / entry.file)
    assert report.ok and report.stream_ends == entry.stream_ends and report.stop_ns == entry.stop_ns


def test_health_and_events_are_recorded_by_arrival_time(tmp_path: Path) -> None:
    rec = Recorder(SessionWriter(tmp_path / "s"), min_free_bytes=0)
    host_stamped = Health(header=Header(stamp_ns=5 * 10**18, seq=1), node="lio", service="lio")
    rec.write("lio/health", host_stamped, 0)  # nothing recording: not recorded
    rec.start(bound=at_ms(0))
    rec.write("lio/health", host_stamped.model_copy(update={"header": Header(stamp_ns=5 * 10**18, seq=2)}), 0)
    rec.write("recorder/events", event("status", stamp_ns=3), 0)  # stamped before the start: by arrival
    rec.stop(at_ms(10))
    rec.write("lio/health", host_stamped, 0)  # after the stop: not recorded
    entry = load_manifest(tmp_path / "s").episodes[0]  # nothing rig-stamped to wait for: closed at once
    assert entry.status == "complete"
    assert {k: v.count for k, v in entry.streams.items()} == {"lio/health": 1, "recorder/events": 1}
    assert rec.outside["lio/health"] == 2 and not check_episode(tmp_path / "s" / entry.file).problems


def test_shutdown_closes_every_open_episode_and_says_what_was_cut_short(tmp_path: Path) -> None:
    rec = Recorder(SessionWriter(tmp_path / "s"), min_free_bytes=0)
    rec.start(bound=at_ms(0))
    for k in range(10):
        rec.write("lidar/imu", imu(k), 0)
        rec.write("gripper/width", width(k), 0)
    rec.stop(at_ms(100))  # the gripper is past 100 ms, the IMU (at 45 ms) is not
    rec.start(bound=at_ms(200))
    rec.write("gripper/width", width(5), 0)  # 250 ms: into episode 1
    rec.shutdown()
    first, second = load_manifest(tmp_path / "s").episodes
    assert (first.status, first.stop_reason) == ("complete", "stopped")
    assert first.stream_ends == {"gripper/width": CAUGHT_UP, "lidar/imu": CUT_SHORT}
    assert (second.status, second.stop_reason) == ("complete", "recorder stopped")
    assert second.streams["gripper/width"].count == 1
    meta = EpisodeReader(tmp_path / "s" / first.file).metadata
    assert json.loads(meta["umi3d.episode_end"]["stream_ends"])["lidar/imu"] == CUT_SHORT
    assert int(meta["umi3d.episode"]["start_ns"]) == 10**9


def test_a_start_before_the_previous_stop_moves_to_it(tmp_path: Path) -> None:
    rec = Recorder(SessionWriter(tmp_path / "s"), min_free_bytes=0)
    rec.start(bound=at_ms(0))
    rec.stop(at_ms(100))
    status = rec.start(bound=at_ms(50))
    assert "previous stop" in status["warning"] and status["episode"]["start_ns"] == at_ms(100).ns


def test_bounds_come_from_the_command_the_rig_clock_or_loudly_the_host_clock() -> None:
    rig = RigClock()
    clock = EpisodeClock(rig, tolerance_s=60.0)
    host = 2_000 * 10**9
    late = clock.bound(event("start"), host)
    assert late.clock == FROM_HOST_CLOCK and late.ns == host and "no TimeSync" in (late.warning or "")
    assert clock.bound(event("start", stamp_ns=123), host) == Bound(123, FROM_COMMAND)  # no clock to doubt it
    rig.update(
        TimeSync(
            header=Header(stamp_ns=1_000 * 10**9),
            pps_locked=True,
            gprmc_locked=True,
            rig_second=1_000,
            last_pps_ns=1_000 * 10**9,
            host_offset_ns=500 * 10**9,  # the host clock is 500 s ahead of the rig
            drift_ppm=0.0,
            fit_points=3,
        )
    )
    assert clock.bound(event("stop"), host) == Bound(1_500 * 10**9, FROM_RIG_CLOCK)
    exact = 1_500 * 10**9 - 7
    assert clock.bound(event("stop", stamp_ns=exact), host) == Bound(exact, FROM_COMMAND)
    wrong = clock.bound(event("stop", stamp_ns=host), host)  # host time sent as if it were rig time
    assert wrong.clock == FROM_RIG_CLOCK and wrong.ns == 1_500 * 10**9 and "+500.0 s" in (wrong.warning or "")


def test_bad_messages_are_counted_not_fatal(tmp_path: Path) -> None:
    rec = Recorder(SessionWriter(tmp_path / "s"), min_free_bytes=0)
    rec.start(bound=at_ms(0))
    bad = Imu.model_construct(header=Header(stamp_ns=-5), gyro=(0, 0, 0), acc=(0, 0, 0))
    rec.write("lidar/imu", bad, 0)
    rec.write("lidar/imu", imu(1), 0)
    assert rec.rejected == 1 and "negative" in (rec.last_error or "")
    rec.shutdown()
    assert rec.last is not None and rec.last.messages == 1


def test_the_guard_refuses_to_start_without_room(tmp_path: Path) -> None:
    rec = Recorder(SessionWriter(tmp_path / "s"), min_free_bytes=1 << 60)
    status = rec.start()
    assert not status["recording"] and "not starting" in status["error"] and rec.disk_full
    assert not list((tmp_path / "s").glob("*.mcap"))


def test_inbox_bounds_bytes_and_counts_what_it_drops() -> None:
    inbox = Inbox(max_items=100, max_bytes=1000)
    assert inbox.put_nowait("a", 600, "camera/image")
    assert not inbox.put_nowait("b", 600, "camera/image")  # would exceed the byte budget
    assert inbox.put_nowait("c", 10, "lidar/imu")
    inbox.put_control("cmd")  # commands always get in
    assert [inbox.get(0.1) for _ in range(3)] == ["a", "c", "cmd"]
    assert inbox.get(0.01) is None
    assert dict(inbox.dropped) == {"camera/image": 1} and inbox.nbytes == 0
