"""What one message's Python work costs after an idle gap, against the same work done warm.

    python benchmarks/coldpath.py [--gap-ms 50] [--rounds 120]

At a sensor's rate a process sleeps between messages (50 ms at 20 Hz). On a shared VM the CPU's
caches and TLBs lose our code while it sleeps, and every step of the next message runs cold. This
benchmark times each step of the typed path (build the message, encode it, decode it) three ways, in
one process on one core, and prints one JSON object per (case, step):

    cold_us   after a `--gap-ms` sleep (what the bus benchmark's typed messages pay at the sensor rate)
    spun_us   after the same sleep and a 2 ms busy spin (if this is warm, the cost was the clock waking up)
    warm_us   right after the same step ran once (the codec's own cost)
    ratio     cold / warm

A `dict(a=1, b=2)` is timed the same way as the peer: code that is not ours at all. If it too costs tens
of µs cold, the gap between typed and raw latency at the sensor rate is the machine, not the codec.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import bus as bus_bench  # noqa: E402  (the bus benchmark's messages, so both measure the same thing)

from umi3d.runtime import codec  # noqa: E402

CASES = ("image_bayer_20hz", "cloud_20k_10hz", "imu_200hz")
SPIN_S = 0.002


def steps(case: str, buffers: dict) -> dict[str, Callable[[], object]]:  # type: ignore[type-arg]
    msg = bus_bench.make_case(case, 1, 123, buffers)
    enc = codec.encode(msg)
    payload = bytes(enc.payload) if enc.payload is not None else None  # what a subscriber holds
    return {
        "build": lambda: bus_bench.make_case(case, 1, 123, buffers),
        "encode": lambda: codec.encode(msg),
        "decode": lambda: codec.decode(enc.schema_id, enc.meta, payload),
    }


def time_us(fn: Callable[[], object]) -> float:
    t = time.perf_counter_ns()
    fn()
    return (time.perf_counter_ns() - t) / 1e3


def measure(fn: Callable[[], object], gap_s: float, rounds: int) -> dict[str, float]:
    cold, spun, warm = [], [], []
    fn()  # imports, first-call caches
    for _ in range(rounds):
        time.sleep(gap_s)
        cold.append(time_us(fn))
        time.sleep(gap_s)
        t = time.perf_counter()
        while time.perf_counter() - t < SPIN_S:
            pass
        spun.append(time_us(fn))
        fn()
        warm.append(time_us(fn))
    med = {name: float(np.median(v)) for name, v in (("cold", cold), ("spun", spun), ("warm", warm))}
    return {
        "cold_us": round(med["cold"], 1),
        "cold_p99_us": round(float(np.percentile(cold, 99)), 1),
        "spun_us": round(med["spun"], 1),
        "warm_us": round(med["warm"], 1),
        "ratio": round(med["cold"] / med["warm"], 1) if med["warm"] > 0 else float("nan"),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--gap-ms", type=float, default=50.0, help="idle time before each cold call")
    ap.add_argument("--rounds", type=int, default=120)
    ap.add_argument("--core", type=int, default=max(os.sched_getaffinity(0)), help="pin to this core")
    args = ap.parse_args()
    os.sched_setaffinity(0, {args.core})
    gap_s = args.gap_ms / 1e3
    common = {"benchmark": "coldpath", "gap_ms": args.gap_ms, "core": args.core}
    peer = measure(lambda: dict(a=1, b=2), gap_s, args.rounds)  # noqa: C408  (a builtin call, on purpose)
    print(json.dumps({**common, "case": "peer", "step": "dict(a=1, b=2)", **peer}), flush=True)
    buffers = bus_bench.buffers()
    for case in CASES:
        for step, fn in steps(case, buffers).items():
            result = measure(fn, gap_s, args.rounds)
            print(json.dumps({**common, "case": case, "step": step, **result}), flush=True)


if __name__ == "__main__":
    main()
