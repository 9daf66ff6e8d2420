"""A recording replayed into an .rrd file holds the viewer's entities (read back with the rerun SDK)."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa
import rerun as rr

from schemas import Header, Image, PoseQuality
from services.recorder import EpisodeWriter
from services.recorder.rigmix import HEIGHT, WIDTH, RigMix
from services.viewer.replay import replay


def marker_jpeg() -> np.ndarray:
    """A frame with the two finger markers (ids 0 and 1, DICT_4X4_50) where UMI's fingers carry them."""
    img = np.full((HEIGHT, WIDTH), 200, np.uint8)
    aruco = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    for marker_id, x in ((0, 300), (1, 820)):
        img[700:860, x : x + 160] = cv2.aruco.generateImageMarker(aruco, marker_id, 160)
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 95])
    assert ok
    return np.frombuffer(buf.tobytes(), np.uint8)


def entities(rrd: Path) -> dict[str, dict[str, object]]:
    """entity path → {column name → all values}, from the .rrd file."""
    out: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for chunk in rr.chunk.RrdReader(rrd).stream():
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            column = batch.column(name)
            if pa.types.is_timestamp(column.type) or pa.types.is_duration(column.type):
                # Nanosecond timelines as int64: as Python datetimes they would need pandas.
                column = column.cast(pa.int64())
            out[chunk.entity_path][name] += column.to_pylist()
    return out


def test_replay_writes_the_expected_entities(tmp_path: Path) -> None:
    path = tmp_path / "e.mcap"
    jpeg = marker_jpeg()
    with EpisodeWriter(path) as ep:
        for stamp, stream, msg in RigMix(seed=5).schedule(3.0):
            if stream == "camera/image":
                msg = msg.model_copy(update={"data": jpeg})
            if stream == "lio/pose" and stamp > 2_500_000_000:  # LIO loses confidence near the end
                msg = msg.model_copy(update={"quality": PoseQuality(ok=False, flags=["degenerate"])})
            ep.write(stream, msg)
        mono = np.arange(48 * 64, dtype=np.uint8).reshape(48, 64)
        ep.write(
            "camera/raw",
            Image(
                header=Header(stamp_ns=2_000_000_000),
                encoding="mono8",
                width=64,
                height=48,
                exposure_start_ns=0,
                exposure_end_ns=0,
                data=mono,
            ),
        )
    rrd = tmp_path / "e.rrd"
    counts = replay(path, save=rrd)
    assert counts["Image"] == 61 and counts["PointCloud"] == 30 and counts["Pose"] == 90

    got = entities(rrd)
    expect = {
        "/world": "ViewCoordinates:xyz",
        "/world/lidar": "Transform3D:translation",
        "/world/lidar/scan": "Points3D:positions",
        "/world/map": "Points3D:positions",
        "/world/trajectory/lidar": "LineStrips3D:strips",
        "/camera/image": "EncodedImage:blob",
        "/camera/raw": "Image:buffer",
        "/camera/image/markers": "LineStrips2D:labels",
        "/quality/lidar/flags": "TextLog:text",
        "/quality/lidar/condition_number": "Scalars:scalars",
        "/gripper/width_mm": "Scalars:scalars",
        "/lidar/imu/gyro": "Scalars:scalars",
        "/sync/host_offset_ms": "Scalars:scalars",
        "/sync/status": "TextLog:text",
        "/health/lio": "TextDocument:text",
        "/health/lio/cloud/rate_hz": "Scalars:scalars",
        "/health/lio/value/lag_ms": "Scalars:scalars",
        "/recorder/events": "TextLog:text",
    }
    missing = {e: c for e, c in expect.items() if c not in got.get(e, {})}
    assert not missing, f"missing entities/components: {missing}; have {sorted(got)}"

    assert len(got["/world/lidar"]["Transform3D:translation"]) == 30  # one per LIO pose of the lidar frame
    assert len(got["/world/camera"]["Transform3D:translation"]) == 60
    assert len(got["/camera/image"]["EncodedImage:blob"]) == 60
    labels = [lab for row in got["/camera/image/markers"]["LineStrips2D:labels"] for lab in (row or [])]
    assert any(lab.startswith("left") for lab in labels) and any(lab.startswith("right") for lab in labels)
    assert any(lab.endswith(" mm") for lab in labels)  # the gripper width rides on the marker labels
    flags = [t for row in got["/quality/lidar/flags"]["TextLog:text"] for t in (row or [])]
    assert any("degenerate" in t for t in flags)
    # Accumulated map: scans placed in the world by the lidar pose, voxel-downsampled.
    map_rows = got["/world/map"]["Points3D:positions"]
    assert 1000 < len(map_rows[-1]) <= 3 * 20_000
