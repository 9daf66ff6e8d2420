"""The sync service as a process reading the STM32 twin through a real pty, with every fault injected."""

from __future__ import annotations

import time

import pytest

from schemas import CameraTrigger, Health, TimeSync
from tests.services.sync.helpers import Rig
from umi3d.runtime.rigclock import RigClock

DRIFT_PPM = 50.0
# World seconds (the twin starts 2.5 s before t = 0). The byte faults must reach a service that has the
# port open: bytes the twin writes before the first open, or between the replug and the reopen, are stale
# and flushed on open by design, so a fault sent then is never seen. Hence the first fault comes well after
# the twin's start-up (checked below) and the replug comes last.
FAULTS = ["corrupt@12", "truncate@14.02", "garbage@16.02", "miss_pps@17.9", "backwards@20.9", "replug@23.5:2"]
FIRST_FAULT_S = 12.0


@pytest.mark.slow
@pytest.mark.realtime  # a 60 s drift fit from host arrival times, and host → rig within 3 ms
def test_faults_are_counted_service_survives_and_drift_is_found_after_60_s(rig: Rig) -> None:
    clock, triggers = rig.collect("sync", "clock", TimeSync), rig.collect("sync", "trigger", CameraTrigger)
    health = rig.collect("sync", "health", Health)
    # The service first: it waits for the port (retrying with backoff) as for a board not plugged in yet.
    rig.start_service("sync", "--port", str(rig.run_dir / "stm32"))
    rig.wait_alive("sync")
    faults = [a for f in FAULTS for a in ("--fault", f)]
    # PPS edges fall on whole rig seconds, so the world's start sets their phase: put them at x.5 s of
    # world time. Then each byte fault lands on a trigger frame and only miss_pps removes a PPS (with a
    # random phase a fault hit a PPS frame about one run in seven: missed_pps 2 or 3).
    t0_ns = (time.time_ns() + 2_500_000_000) // 1_000_000_000 * 1_000_000_000 + 1_500_000_000
    model = rig.start_twin("--drift-ppm", str(DRIFT_PPM), *faults, t0_ns=t0_ns)
    opened = health.wait_for(lambda h: h.values.get("port_opens", 0) >= 1, timeout=30.0)
    first_fault_host_ns = model.host_from_rig(model.rig_t0_ns + round(FIRST_FAULT_S * 1e9))
    assert opened and opened[0].header.stamp_ns < first_fault_host_ns - 1_000_000_000, (
        "the service had not opened the twin's port a second before the first fault: "
        f"start-up too slow for this test\n{rig.log('sync')}"
    )
    rig_clock = RigClock()
    deadline = time.monotonic() + 100
    while time.monotonic() < deadline:
        done = clock.wait_for(lambda m: m.fit_points >= 61, timeout=1.0)
        assert rig.alive("sync"), rig.log("sync")
        if done:
            break
    syncs = [m for m in clock.items if isinstance(m, TimeSync)]
    last = syncs[-1]
    assert last.fit_points >= 61, rig.log("sync")
    assert abs(last.drift_ppm - DRIFT_PPM) < 5.0, [round(s.drift_ppm, 2) for s in syncs[-10:]]
    assert last.pps_locked and last.gprmc_locked and last.missed_pps == 1

    # Every trigger is stamped with its true edge time, and the stream resumed after the replug.
    got = [t for t in triggers.items if isinstance(t, CameraTrigger)]
    assert all(t.header.stamp_ns == model.trigger_ns(t.index) for t in got)
    indices = [t.index for t in got]
    assert indices == sorted(indices) and len(got) > 55 * 20
    replug_k = model.first_trigger_at_or_after(model.rig_t0_ns + 23_500_000_000)
    assert any(k > replug_k + 60 for k in indices)

    h = [m for m in health.items if isinstance(m, Health)][-1]
    assert h.state == "running"
    assert h.rejected.get("crc", 0) >= 1 and h.rejected.get("truncated", 0) >= 1
    assert h.rejected.get("garbage", 0) >= 1
    assert h.rejected.get("backwards_second") == 1 and h.rejected.get("gprmc_mismatch") == 1
    assert h.values["missed_pps"] == 1 and h.values["port_losses"] >= 1 and h.values["port_opens"] >= 2

    # Host time converts to rig time within the link's latency (the twin writes on time, the pty is fast).
    rig_clock.update(last)
    host = time.time_ns()
    assert abs(rig_clock.to_rig(host) - model.rig_from_host(host)) < 3_000_000  # type: ignore[operator]
