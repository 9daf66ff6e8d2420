"""Where the viewer's rerun data goes: a local web viewer (127.0.0.1 only), a running server, a file.

`rr.serve_grpc()`/`rr.serve_web_viewer()` bind 0.0.0.0 and take no address, so the web viewer is the
`rerun` CLI in a child process with `--bind 127.0.0.1`, and the SDK connects to it over loopback.
Analytics are switched off first (`rerun analytics disable`; the native viewer and CLI honour it).
Note that the *browser* page of the web viewer still tries to reach rerun's and Google's hosts; it
works without them (see the dataflow note), and browser tests must block every non-loopback name.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import rerun as rr


def disable_analytics() -> None:
    subprocess.run(
        [sys.executable, "-m", "rerun", "analytics", "disable"], capture_output=True, timeout=30, check=False
    )


class WebViewer:
    """`rerun --serve-web --bind 127.0.0.1` as a child process."""

    def __init__(self, grpc_port: int, web_port: int, memory_limit: str = "2GiB"):
        disable_analytics()
        self.grpc_port, self.web_port = grpc_port, web_port
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "rerun",
                "--serve-web",
                "--bind",
                "127.0.0.1",
                "--port",
                str(grpc_port),
                "--web-viewer-port",
                str(web_port),
                "--server-memory-limit",
                memory_limit,
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            env={**os.environ, "RERUN_ANALYTICS": "0"},
            # `python -m rerun` runs the native binary as its child: stop the whole group, or the binary
            # outlives us (found orphaned after the test suite).
            start_new_session=True,
        )
        _wait_for_port(grpc_port, self.proc)

    @property
    def grpc_url(self) -> str:
        return f"rerun+http://127.0.0.1:{self.grpc_port}/proxy"

    @property
    def page_url(self) -> str:
        return (
            f"http://127.0.0.1:{self.web_port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{self.grpc_port}%2Fproxy"
        )

    def close(self) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.proc.pid, signal.SIGTERM)
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()


def _wait_for_port(port: int, proc: subprocess.Popen, timeout_s: float = 30.0) -> None:  # type: ignore[type-arg]
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"rerun server exited: {proc.stderr.read().decode() if proc.stderr else ''}")
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    raise TimeoutError(f"rerun server did not listen on 127.0.0.1:{port}")


def open_recording(
    name: str, *, save: Path | None = None, connect_url: str = "", web: WebViewer | None = None
) -> rr.RecordingStream:
    """A recording stream with the sinks asked for (several at once)."""
    rec = rr.RecordingStream("umi3d", recording_id=name)
    sinks = []
    if save is not None:
        sinks.append(rr.FileSink(str(save)))
    url = connect_url or (web.grpc_url if web is not None else "")
    if url:
        sinks.append(rr.GrpcSink(url))
    if sinks:
        rec.set_sinks(*sinks)
    return rec
