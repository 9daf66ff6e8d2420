"""Every put carries the sender's time: `published_ns` lies between the put and the receipt."""

from __future__ import annotations

import threading
import time

from schemas import Header, Imu
from umi3d.runtime.bus import Bus, BusConfig, decode_sample, published_ns
from umi3d.runtime.launcher import free_port


def test_published_ns_is_the_senders_put_time() -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    receiver = Bus(BusConfig(listen=[endpoint]))
    sender = Bus(BusConfig(connect=[endpoint], listen=[]))
    got: list[tuple[int, int | None, int]] = []
    arrived = threading.Event()

    def on_sample(sample) -> None:  # type: ignore[no-untyped-def]
        got.append((time.time_ns(), published_ns(sample), decode_sample(sample, Imu).header.seq))
        arrived.set()

    try:
        receiver.subscribe_raw("test/ts/imu", on_sample)
        pub = sender.publisher("test/ts/imu", Imu, drop=False)
        deadline = time.monotonic() + 10
        while not pub.has_subscribers and time.monotonic() < deadline:
            time.sleep(0.01)
        for seq in range(5):
            msg = Imu(header=Header(stamp_ns=1, seq=seq), gyro=(0, 0, 0), acc=(0, 0, 9.8))
            before = time.time_ns()
            arrived.clear()
            pub.put(msg)
            after_put = time.time_ns()
            assert arrived.wait(5)
            received, published, got_seq = got[-1]
            assert got_seq == seq and published is not None
            assert before <= published <= min(after_put, received)  # stamped during the put
    finally:
        sender.close()
        receiver.close()
