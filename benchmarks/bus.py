"""Bus benchmark: our typed messages against raw zenoh bytes of the same size, between two processes.

    python benchmarks/bus.py [--seconds 5] [--burst 300]

For each case it prints one JSON object per transport ("typed", "raw") and one with the ratios:
latency p50/p99 at the sensor's rate (one-way, sender and receiver share the host clock) and
throughput (a burst sent as fast as the bus takes it). "typed" includes building the message header,
encoding, zenoh, and decoding to a message with numpy views; "raw" sends prepared bytes and receives
`to_bytes()` — the floor any zenoh user pays. Each latency is split where it goes, at zenoh's put
timestamp and at the subscriber callback's entry: send (build, encode, put), wire, receive (decode).
"""

from __future__ import annotations

import argparse
import json
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import zenoh

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from schemas import EpisodeEvent, Header, Image, Imu, PointCloud  # noqa: E402
from umi3d.runtime.bus import Bus, BusConfig, decode_sample, published_ns  # noqa: E402
from umi3d.runtime.launcher import free_port  # noqa: E402

STAMP = struct.Struct("<q")
JPEG_BYTES = 180_000  # a 1280×1024 q90 JPEG of a real scene is ~150–250 kB


def make_case(name: str, seq: int, stamp_ns: int, buffers: dict[str, bytearray]):  # type: ignore[no-untyped-def]
    h = Header(stamp_ns=stamp_ns, seq=seq, frame_id="bench")
    if name == "small_1kb":
        return EpisodeEvent(header=h, kind="status", note="x" * 880)
    if name == "imu_200hz":
        return Imu(header=h, gyro=(0.01, -0.02, 0.03), acc=(0.0, 0.0, 9.81))
    if name in IMAGE_SHAPES:
        encoding, shape = IMAGE_SHAPES[name]
        return Image(
            header=h,
            encoding=encoding,
            width=1280,
            height=1024,
            exposure_start_ns=stamp_ns,
            exposure_end_ns=stamp_ns,
            trigger_index=seq,
            data=np.frombuffer(buffers[name], np.uint8).reshape(shape),
        )
    if name == "cloud_20k_10hz":
        c = buffers["cloud"]
        return PointCloud(
            header=h,
            xyz=c["xyz"],
            reflectivity=c["refl"],
            tag=c["tag"],
            line=c["line"],
            t_offset_ns=c["t"],
            period_ns=100_000_000,
        )
    raise KeyError(name)


# The camera's own raw frame is its Bayer mosaic (1.3 MB, what `encoding: raw` publishes); RGB (3.9 MB) is
# what the official stack writes after demosaicing.
IMAGE_SHAPES = {
    "image_bayer_20hz": ("bayer_rggb8", (1024, 1280)),
    "image_raw_20hz": ("rgb8", (1024, 1280, 3)),
    "image_jpeg_20hz": ("jpeg", (JPEG_BYTES,)),
}
CASES = {  # name: (rate_hz, schema)
    "small_1kb": (100.0, EpisodeEvent),
    "imu_200hz": (200.0, Imu),
    "image_bayer_20hz": (20.0, Image),
    "image_raw_20hz": (20.0, Image),
    "image_jpeg_20hz": (20.0, Image),
    "cloud_20k_10hz": (10.0, PointCloud),
}


def buffers() -> dict:  # type: ignore[type-arg]
    rng = np.random.default_rng(0)
    n = 20_000
    return {
        **{
            name: bytearray(rng.integers(0, 256, int(np.prod(shape)), dtype=np.uint8).tobytes())
            for name, (_, shape) in IMAGE_SHAPES.items()
        },
        "cloud": _cloud_arrays(rng, n),
    }


def _cloud_arrays(rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    """A scan as the LiDAR service assembles it: arrays in one buffer laid out by `codec.allocate`."""
    from umi3d.runtime.codec import allocate

    a = allocate(PointCloud, xyz=(n, 3), reflectivity=(n,), tag=(n,), line=(n,), t_offset_ns=(n,))
    a["xyz"][:] = rng.standard_normal((n, 3))
    a["reflectivity"][:] = rng.integers(0, 255, n)
    a["line"][:] = rng.integers(0, 4, n)
    a["t_offset_ns"][:] = np.arange(n) * 5000
    return {
        "xyz": a["xyz"],
        "refl": a["reflectivity"],
        "tag": a["tag"],
        "line": a["line"],
        "t": a["t_offset_ns"],
    }


# -- the receiving process ------------------------------------------------------------------------------


def sink(endpoint: str) -> None:
    bus = Bus(BusConfig(listen=[endpoint]))
    lat: dict[str, list[tuple[int, int, int, int]]] = {}  # (total, send, wire, receive) ns per message
    first_last: dict[str, list[int]] = {}
    lock = threading.Lock()
    done = threading.Event()

    def record(tag: str, stamp_ns: int, sample: zenoh.Sample, called_ns: int) -> None:
        """Split each message's latency at zenoh's put timestamp and at the callback's entry: send (build,
        encode, put), wire (zenoh from put to our callback) and receive (decode)."""
        now = time.time_ns()
        put_ns = published_ns(sample) or called_ns
        with lock:
            lat.setdefault(tag, []).append(
                (now - stamp_ns, put_ns - stamp_ns, called_ns - put_ns, now - called_ns)
            )
            fl = first_last.setdefault(tag, [now, now, 0])
            fl[1], fl[2] = now, fl[2] + 1

    def on_typed(tag: str, schema: type) -> Callable[[zenoh.Sample], None]:
        def on_sample(sample: zenoh.Sample) -> None:
            called_ns = time.time_ns()
            msg = decode_sample(sample, schema)  # what Bus.subscribe runs before its handler
            record(tag, msg.header.stamp_ns, sample, called_ns)

        return on_sample

    def on_raw(tag: str) -> Callable[[zenoh.Sample], None]:
        def on_sample(sample: zenoh.Sample) -> None:
            called_ns = time.time_ns()
            record(tag, STAMP.unpack_from(sample.payload.to_bytes())[0], sample, called_ns)

        return on_sample

    for case, (_, schema) in CASES.items():
        for phase in ("lat", "tput"):
            tag = f"{case}/{phase}"
            bus.subscribe_raw(f"bench/typed/{tag}", on_typed(f"typed/{tag}", schema))
            bus.subscribe_raw(f"bench/raw/{tag}", on_raw(f"raw/{tag}"))

    def on_query(q: zenoh.Query) -> None:
        with lock:
            q.reply(q.key_expr, json.dumps({"lat": lat, "first_last": first_last}))
            lat.clear()
            first_last.clear()
        if q.parameters.get("quit") == "1":
            done.set()

    bus.session.declare_queryable("bench/results", on_query)
    bus.declare_alive("bench/alive/sink")
    done.wait(600)
    time.sleep(0.2)
    bus.close()


# -- the sending process ------------------------------------------------------------------------------


def fetch(bus: Bus, quit_: bool = False) -> dict:  # type: ignore[type-arg]
    for reply in bus.session.get("bench/results" + ("?quit=1" if quit_ else ""), timeout=10):
        return json.loads(reply.ok.payload.to_bytes())
    raise TimeoutError("sink did not answer")


def make_senders(bus: Bus, case: str, phase: str, bufs: dict) -> dict:  # type: ignore[type-arg]
    """One send(seq) per transport, publishing on that transport's key for this case and phase."""
    schema = CASES[case][1]
    typed_pub = bus.publisher(f"bench/typed/{case}/{phase}", schema, drop=phase == "lat")
    cc = zenoh.CongestionControl.DROP if phase == "lat" else zenoh.CongestionControl.BLOCK
    raw_pub = bus.session.declare_publisher(f"bench/raw/{case}/{phase}", congestion_control=cc)
    raw = bytearray(_raw_payload(case, bufs))

    def send_typed(seq: int) -> None:
        typed_pub.put(make_case(case, seq, time.time_ns(), bufs))

    def send_raw(seq: int) -> None:
        STAMP.pack_into(raw, 0, time.time_ns())
        raw_pub.put(raw)

    return {"typed": send_typed, "raw": send_raw}


def run_case(bus: Bus, case: str, seconds: float, burst: int, rounds: int, bufs: dict) -> list[dict]:  # type: ignore[type-arg]
    """Latency: typed and raw messages interleaved at the sensor rate, so both see the same machine load.
    Throughput: alternating bursts, `rounds` each, median rate."""
    rate = CASES[case][0]
    senders = make_senders(bus, case, "lat", bufs)
    time.sleep(0.3)  # let the subscriptions match before counting
    n = int(seconds * rate)
    t_next = time.perf_counter()
    for seq in range(n):
        t_next += 1.0 / rate
        while (wait := t_next - time.perf_counter()) > 0:
            time.sleep(wait)
        # Alternate who goes first: the first message of a pair also pays the receiver's wake-up.
        for transport in ("typed", "raw") if seq % 2 else ("raw", "typed"):
            senders[transport](seq)
    time.sleep(0.5)
    latency = fetch(bus)["lat"]
    senders = make_senders(bus, case, "tput", bufs)
    time.sleep(0.3)
    rates: dict[str, list[float]] = {"typed": [], "raw": []}
    received: dict[str, int] = {"typed": 0, "raw": 0}
    for _ in range(rounds):
        for transport in ("typed", "raw"):
            for seq in range(burst):
                senders[transport](seq)
            time.sleep(0.3)
            first, last, count = fetch(bus)["first_last"].get(f"{transport}/{case}/tput", [0, 0, 0])
            received[transport] += count
            if count > 1 and last > first:
                rates[transport].append((count - 1) / ((last - first) / 1e9))
    payload = len(_raw_payload(case, bufs))
    rows = []
    for transport in ("typed", "raw"):
        parts_ms = (
            np.array(latency.get(f"{transport}/{case}/lat", [[np.nan] * 4]), float).reshape(-1, 4) / 1e6
        )
        lat_ms = parts_ms[:, 0]
        tput = float(np.median(rates[transport])) if rates[transport] else float("nan")
        rows.append(
            {
                "case": case,
                "transport": transport,
                "bytes": payload,
                "latency_p50_ms": round(float(np.percentile(lat_ms, 50)), 4),
                "latency_p99_ms": round(float(np.percentile(lat_ms, 99)), 4),
                # Where the p50 goes: send (build + encode + put), wire (zenoh), receive (decode).
                **{
                    f"{part}_p50_ms": round(float(np.median(parts_ms[:, i])), 4)
                    for i, part in enumerate(("send", "wire", "receive"), start=1)
                },
                "wire_p99_ms": round(float(np.percentile(parts_ms[:, 2], 99)), 4),
                "received": len(lat_ms),
                "sent": n,
                "throughput_msg_s": round(tput, 1),
                "throughput_mb_s": round(tput * payload / 1e6, 1),
                "burst_received": received[transport],
                "burst_sent": burst * rounds,
            }
        )
    return rows


def _raw_payload(case: str, bufs: dict) -> bytes:  # type: ignore[type-arg]
    """Raw zenoh sends the same number of bytes the typed message's payload would carry."""
    from umi3d.runtime.codec import encode

    enc = encode(make_case(case, 0, 0, bufs))
    return bytes(enc.payload if enc.payload is not None else enc.meta)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=5.0, help="duration of each latency run")
    parser.add_argument("--burst", type=int, default=300, help="messages per throughput burst")
    parser.add_argument("--rounds", type=int, default=3, help="throughput bursts per transport")
    parser.add_argument("--sink", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.sink:
        sink(args.sink)
        return
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc = subprocess.Popen([sys.executable, __file__, "--sink", endpoint])
    bus = Bus(BusConfig(connect=[endpoint], listen=[]))
    while not bus.alive("bench/alive/*"):
        time.sleep(0.1)
    bufs = buffers()
    try:
        for case in CASES:
            typed, raw = run_case(bus, case, args.seconds, args.burst, args.rounds, bufs)
            print(json.dumps(typed), flush=True)
            print(json.dumps(raw), flush=True)
            print(
                json.dumps(
                    {
                        "case": case,
                        "transport": "typed/raw",
                        "latency_p50_ratio": round(typed["latency_p50_ms"] / raw["latency_p50_ms"], 3),
                        "latency_p99_ratio": round(typed["latency_p99_ms"] / raw["latency_p99_ms"], 3),
                        "throughput_ratio": round(raw["throughput_msg_s"] / typed["throughput_msg_s"], 3),
                        "note": "ratios > 1 mean typed is slower (time per message, typed over raw)",
                    }
                ),
                flush=True,
            )
    finally:
        fetch(bus, quit_=True)
        bus.close()
        proc.wait(10)


if __name__ == "__main__":
    main()
