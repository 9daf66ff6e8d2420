"""Frame <-> trigger pairing by counter, checked by the camera clock: drops never shift later pairings."""

from __future__ import annotations

import numpy as np

from services.camera.backends.base import Frame
from services.camera.core import TriggerPairer
from umi3d.sim.clock import RigClockModel

MODEL = RigClockModel.for_sim(1_780_000_000_400_000_000, drift_ppm=40.0)
EXPOSURE_NS, READOUT_NS = 5_000_000, 8_000_000
PIX = np.zeros((2, 2), np.uint8)


def camera(n: int, miss=(), lose=(), spurious=(), restart_at=None, device_clock=True, jitter_ns=0, seed=0):  # type: ignore[no-untyped-def]
    """Frames of a camera on MODEL's triggers k0..k0+n-1 as (arrival host ns, frame, true trigger or None)."""
    rng = np.random.default_rng(seed)
    k0 = MODEL.first_trigger_at_or_after(MODEL.rig_t0_ns)
    out, counter = [], -1
    for i in range(n):
        start = MODEL.trigger_ns(k0 + i)
        if i == restart_at:
            counter = -1
        if i in miss:
            continue
        counter += 1
        if i in lose:
            continue
        host = MODEL.host_from_rig(start + EXPOSURE_NS) + READOUT_NS + int(rng.uniform(0, jitter_ns))
        dev = 3_000_000_000 + (start - MODEL.rig_t0_ns) if device_clock else None
        out.append((host, Frame(PIX, "mono8", counter, dev, host, EXPOSURE_NS), k0 + i))
        if i in spurious:  # a glitch on the trigger line 17 ms later: the camera takes an extra frame
            counter += 1
            dev2 = dev + 17_000_000 if dev is not None else None
            out.append((host + 17_000_000, Frame(PIX, "mono8", counter, dev2, host + 17_000_000), None))
    return k0, out


def run(frames, n_triggers, k0, lost_events=()):  # type: ignore[no-untyped-def]
    """Feed trigger events (as the sync service would, 1 ms after each edge) and frames in time order."""
    pairer = TriggerPairer(EXPOSURE_NS, max_latency_ns=40_000_000, timeout_ns=300_000_000)
    events = [
        (MODEL.host_from_rig(MODEL.trigger_ns(k)) + 1_000_000, "t", k)
        for k in range(k0, k0 + n_triggers)
        if k not in lost_events
    ]
    events += [(host, "f", f) for host, f, _ in frames]
    paired = []
    for host, kind, item in sorted(events, key=lambda e: e[0]):
        if kind == "t":
            pairer.add_trigger(item, MODEL.trigger_ns(item))
        else:
            pairer.add_frame(item)
        paired += pairer.poll(host, MODEL.rig_from_host)
    end = max(e[0] for e in events)
    paired += pairer.poll(end + 2_000_000_000, MODEL.rig_from_host)
    return pairer, paired


def check(paired, frames) -> None:  # type: ignore[no-untyped-def]
    truth = {id(f): k for _, f, k in frames}
    for p in paired:
        assert p.trigger_index == truth[id(p.frame)], (p.frame.frame_counter, p.trigger_index)
        assert p.trigger_rig_ns == MODEL.trigger_ns(p.trigger_index)


def test_every_frame_gets_its_own_trigger() -> None:
    k0, frames = camera(200)
    pairer, paired = run(frames, 200, k0)
    check(paired, frames)
    assert len(paired) == 200 and pairer.counts == {}


def test_a_missed_trigger_is_reported_and_later_frames_keep_their_triggers() -> None:
    k0, frames = camera(100, miss={30})
    pairer, paired = run(frames, 100, k0)
    check(paired, frames)
    assert len(paired) == 99
    assert pairer.counts == {"trigger_without_frame": 1, "counter_mismatch": 1}


def test_a_frame_lost_in_transport_is_reported_without_a_mismatch() -> None:
    k0, frames = camera(100, lose={10, 11, 60})
    pairer, paired = run(frames, 100, k0)
    check(paired, frames)
    assert len(paired) == 97 and pairer.counts == {"trigger_without_frame": 3}


def test_a_frame_without_a_trigger_is_dropped_and_does_not_shift_later_ones() -> None:
    k0, frames = camera(100, spurious={40})
    pairer, paired = run(frames, 100, k0)
    check(paired, [f for f in frames if f[2] is not None])
    assert len(paired) == 100
    # The glitch advanced the camera's counter: the next frame's counter disagrees, its clock does not.
    assert pairer.counts == {"frame_without_trigger": 1, "counter_mismatch": 1}


def test_a_lost_trigger_event_is_recovered_exactly_from_the_grid() -> None:
    k0, frames = camera(60)
    pairer, paired = run(frames, 60, k0, lost_events={k0 + 20, k0 + 21})
    check(paired, frames)
    assert len(paired) == 60 and [p.trigger_index for p in paired if p.interpolated] == [k0 + 20, k0 + 21]
    assert pairer.counts == {"trigger_interpolated": 2}


def test_without_a_device_clock_host_arrival_jitter_is_tolerated() -> None:
    k0, frames = camera(200, miss={50}, lose={120}, device_clock=False, jitter_ns=12_000_000, seed=3)
    pairer, paired = run(frames, 200, k0)
    check(paired, frames)
    assert len(paired) == 198 and pairer.counts["trigger_without_frame"] == 2


def test_a_camera_restart_relocks() -> None:
    k0, frames = camera(80, restart_at=40, miss={39})
    pairer, paired = run(frames, 80, k0)
    check(paired, frames)
    assert len(paired) == 79


def test_triggers_with_no_frames_at_all_are_counted_once() -> None:
    k0, frames = camera(20)
    pairer, paired = run(frames, 60, k0)  # the camera stops after 20 frames, triggers go on
    assert len(paired) == 20 and pairer.counts == {"trigger_without_frame": 40}


def test_a_late_trigger_event_does_not_hold_its_frame_back() -> None:
    """Locked on the first frames; then events come 30 ms after their frames (a busy sync path). Each
    frame waits event_wait (2 ms) and takes the grid's time, which is exact; the late events agree. An
    event that disagrees with the grid (the STM32 restarted) is counted."""
    k0, frames = camera(6)
    pairer = TriggerPairer(EXPOSURE_NS, max_latency_ns=40_000_000, timeout_ns=300_000_000)
    paired = []
    for i, (host, frame, k) in enumerate(frames):
        on_time = i < 3
        if on_time:
            pairer.add_trigger(k, MODEL.trigger_ns(k))
        pairer.add_frame(frame)
        paired += pairer.poll(host, MODEL.rig_from_host)
        if not on_time:
            assert pairer.waiting and not pairer.poll(host + 1_000_000, MODEL.rig_from_host)
            got = pairer.poll(host + 3_000_000, MODEL.rig_from_host)  # event_wait passed
            assert [p.trigger_index for p in got] == [k] and got[0].trigger_rig_ns == MODEL.trigger_ns(k)
            paired += got
            # The event arrives 30 ms after the frame: on the grid, except the last one's.
            pairer.add_trigger(k, MODEL.trigger_ns(k) + (2_000_000 if i == 5 else 0))
    check(paired, frames)
    assert pairer.counts == {"trigger_interpolated": 3, "grid_mismatch": 1}
