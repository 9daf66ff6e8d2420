"""What the operator sees, as rerun entities, from our messages (live or replayed; no bus here).

    world                          view coordinates (Z up)
    world/<frame>                  Transform3D of every posed frame (lidar, camera, tcp) from Pose messages
    world/<frame>/scan             Points3D: the current scan in its own frame, coloured by reflectivity
    world/map                      Points3D: accumulated map (LIO's world-frame snippets, or else scans
                                   placed by the pose of their frame), one point per voxel
    world/trajectory/<frame>       LineStrips3D: the path so far, green where LIO's quality was ok, red not
    quality/<frame>/...            Scalars (condition number, residual, matched points) and a TextLog of
                                   quality-flag changes
    <image stream>                 Image / EncodedImage (the fisheye), with .../markers (finger markers,
                                   LineStrips2D with labels) and the gripper width in their labels
    <gripper stream>_mm            Scalars (and _confidence)
    <imu stream>/gyro|acc          Scalars
    sync/...                       host offset, drift (Scalars) and lock-state changes (TextLog)
    health/<node>                  TextDocument table of the node's streams and values; Scalars at
                                   health/<node>/<stream>/rate_hz and health/<node>/value/<name>
    recorder/events                TextLog of episode starts and stops

Time is the rig clock (`rig_time` timeline) from `header.stamp_ns`.
"""

from __future__ import annotations

import json
from collections import defaultdict

import numpy as np
import rerun as rr

from schemas import EpisodeEvent, GripperWidth, Health, Image, Imu, PointCloud, Pose, RigCalibration, TimeSync
from schemas.base import Message
from services.viewer.map import VoxelMap

TIMELINE = "rig_time"
GOOD, BAD = (40, 200, 80), (230, 50, 50)
_BAYER = {
    "bayer_rggb8": "BayerRGGB8",
    "bayer_bggr8": "BayerBGGR8",
    "bayer_gbrg8": "BayerGBRG8",
    "bayer_grbg8": "BayerGRBG8",
}


class RigView:
    """Logs each message it is given to a rerun recording stream."""

    def __init__(
        self,
        rec: rr.RecordingStream,
        rig: RigCalibration | None = None,
        *,
        map_voxel_m: float = 0.05,
        map_max_points: int = 500_000,
        map_period_s: float = 1.0,
        trajectory_period_s: float = 1.0,
        markers_period_s: float = 0.5,
        scan_max_points: int = 40_000,
    ):
        self.rec, self.rig = rec, rig or RigCalibration()
        self.map = VoxelMap(map_voxel_m, map_max_points)
        self.map_period_ns = int(map_period_s * 1e9)
        self.trajectory_period_ns = int(trajectory_period_s * 1e9)
        self.markers_period_ns = int(markers_period_s * 1e9)
        self.scan_max_points = scan_max_points
        self.poses: dict[str, Pose] = {}  # newest pose of each child frame
        self.paths: dict[str, list[tuple[np.ndarray, bool]]] = defaultdict(list)
        self.flags: dict[str, tuple[str, ...]] = {}
        self.width_m: float | None = None
        self.world_clouds = False  # a world-frame cloud stream (LIO's map) exists: do not accumulate scans
        self.counts: dict[str, int] = defaultdict(int)
        self._last: dict[str, int] = defaultdict(lambda: -(1 << 62))
        self._finder = None
        self._sync_state: tuple[bool, bool] | None = None
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    # -- dispatch ---------------------------------------------------------------------------------------

    def log(self, stream: str, msg: Message) -> None:
        self.rec.set_time(TIMELINE, timestamp=np.datetime64(msg.header.stamp_ns, "ns"))
        handler = _HANDLERS.get(type(msg))
        if handler is not None:
            handler(self, stream, msg)
            self.counts[type(msg).__name__] += 1

    def finish(self) -> None:
        """Log what is rate-limited one last time (the map and trajectories as they are now)."""
        self._log_map()
        for frame in self.paths:
            self._log_path(frame)

    def _due(self, what: str, stamp_ns: int, period_ns: int) -> bool:
        if stamp_ns - self._last[what] < period_ns:
            return False
        self._last[what] = stamp_ns
        return True

    # -- per message type -------------------------------------------------------------------------------

    def _pose(self, stream: str, msg: Pose) -> None:
        frame = msg.child_frame_id
        self.poses[frame] = msg
        self.rec.log(
            f"world/{frame}",
            rr.Transform3D(translation=msg.position, quaternion=rr.Quaternion(xyzw=msg.orientation_xyzw)),
        )
        q = msg.quality
        self.paths[frame].append((np.array(msg.position, np.float32), q.ok))
        if self._due(f"path/{frame}", msg.header.stamp_ns, self.trajectory_period_ns):
            self._log_path(frame)
        base = f"quality/{frame}"
        self.rec.log(f"{base}/condition_number", rr.Scalars(q.condition_number))
        self.rec.log(f"{base}/residual_rms_mm", rr.Scalars(q.residual_rms_m * 1e3))
        self.rec.log(f"{base}/matched_points", rr.Scalars(float(q.matched_points)))
        self.rec.log(f"{base}/ok", rr.Scalars(1.0 if q.ok else 0.0))
        flags = tuple(q.flags)
        if self.flags.get(frame) != flags:
            self.flags[frame] = flags
            level = rr.TextLogLevel.INFO if q.ok else rr.TextLogLevel.WARN
            text = "quality ok" if not flags else "flags: " + ", ".join(flags)
            self.rec.log(f"{base}/flags", rr.TextLog(f"{stream}: {text}", level=level))

    def _log_path(self, frame: str) -> None:
        path = self.paths[frame]
        if len(path) < 2:
            return
        # One strip per run of equal quality, so colour changes where LIO's confidence does.
        strips, colors, start = [], [], 0
        for i in range(1, len(path) + 1):
            if i == len(path) or path[i][1] != path[start][1]:
                strips.append(np.stack([p for p, _ in path[max(start - 1, 0) : i]]))
                colors.append(GOOD if path[start][1] else BAD)
                start = i
        self.rec.log(f"world/trajectory/{frame}", rr.LineStrips3D(strips, colors=colors, radii=0.004))

    def _cloud(self, stream: str, msg: PointCloud) -> None:
        frame, stamp = msg.header.frame_id or "lidar", msg.header.stamp_ns
        if frame == "world":
            self.world_clouds = True
            self.map.add(msg.xyz)
        else:
            xyz, refl = msg.xyz, msg.reflectivity
            if len(xyz) > self.scan_max_points:
                step = int(np.ceil(len(xyz) / self.scan_max_points))
                xyz, refl = xyz[::step], refl[::step]
            colors = _reflectivity_colors(refl) if len(refl) == len(xyz) else None
            self.rec.log(f"world/{frame}/scan", rr.Points3D(xyz, colors=colors, radii=0.01))
            pose = self.poses.get(frame)
            if (
                not self.world_clouds
                and pose is not None
                and self._due(f"acc/{frame}", stamp, self.map_period_ns)
            ):
                T = pose.matrix()
                self.map.add((msg.xyz @ T[:3, :3].T.astype(np.float32)) + T[:3, 3].astype(np.float32))
        if self._due("map", stamp, self.map_period_ns):
            self._log_map()

    def _log_map(self) -> None:
        if len(self.map):
            z = self.map.points[:, 2]
            self.rec.log("world/map", rr.Points3D(self.map.points, colors=_height_colors(z), radii=0.015))

    def _image(self, stream: str, msg: Image) -> None:
        if msg.encoding == "jpeg":
            self.rec.log(stream, rr.EncodedImage(contents=msg.data.tobytes(), media_type="image/jpeg"))
        elif msg.encoding in _BAYER:
            self.rec.log(
                stream,
                rr.Image(
                    bytes=msg.data.tobytes(),
                    width=msg.width,
                    height=msg.height,
                    pixel_format=getattr(rr.PixelFormat, _BAYER[msg.encoding]),
                ),
            )
        else:
            model = {"mono8": "L", "rgb8": "RGB", "bgr8": "BGR"}[msg.encoding]
            self.rec.log(stream, rr.Image(msg.data, color_model=model))
        if self.markers_period_ns >= 0 and self._due(
            f"markers/{stream}", msg.header.stamp_ns, self.markers_period_ns
        ):
            self._markers(stream, msg)

    def _markers(self, stream: str, msg: Image) -> None:
        if self._finder is None:
            from services.viewer.markers import MarkerFinder

            self._finder = MarkerFinder(self.rig.gripper)
        try:
            pixels = msg.pixels() if not msg.encoding.startswith("bayer") else msg.data
        except ValueError:
            return  # a corrupt JPEG: the image itself is still shown
        found = self._finder.find(pixels)
        width = f"  {self.width_m * 1e3:.1f} mm" if self.width_m is not None else ""
        names = sorted(found)
        strips = [np.vstack([found[n], found[n][:1]]) for n in names]
        self.rec.log(
            f"{stream}/markers",
            rr.LineStrips2D(
                strips, labels=[f"{n}{width}" for n in names], colors=[(255, 200, 0)] * len(names), radii=2.0
            ),
        )

    def _gripper(self, stream: str, msg: GripperWidth) -> None:
        self.width_m = msg.width_m
        self.rec.log(f"{stream}_mm", rr.Scalars(msg.width_m * 1e3))
        self.rec.log(f"{stream}_confidence", rr.Scalars(msg.confidence))

    def _imu(self, stream: str, msg: Imu) -> None:
        self.rec.log(f"{stream}/gyro", rr.Scalars(list(msg.gyro)))
        self.rec.log(f"{stream}/acc", rr.Scalars(list(msg.acc)))

    def _sync(self, stream: str, msg: TimeSync) -> None:
        self.rec.log("sync/host_offset_ms", rr.Scalars(msg.host_offset_ns / 1e6))
        self.rec.log("sync/drift_ppm", rr.Scalars(msg.drift_ppm))
        self.rec.log("sync/missed_pps", rr.Scalars(float(msg.missed_pps)))
        state = (msg.pps_locked, msg.gprmc_locked)
        if state != self._sync_state:
            self._sync_state = state
            ok = all(state)
            pps, gprmc = ("locked" if v else "NOT locked" for v in state)
            text = f"PPS {pps}, GPRMC {gprmc}"
            self.rec.log(
                "sync/status", rr.TextLog(text, level=rr.TextLogLevel.INFO if ok else rr.TextLogLevel.WARN)
            )

    def _health(self, stream: str, msg: Health) -> None:
        rows = ["| stream | rate Hz | count | dropped | age ms |", "|---|---:|---:|---:|---:|"]
        for name, s in sorted(msg.streams.items()):
            age = "" if s.age_ms is None else f"{s.age_ms:.0f}"
            rows.append(f"| {name} | {s.rate_hz:.1f} | {s.count} | {s.dropped} | {age} |")
            self.rec.log(f"health/{msg.node}/{name}/rate_hz", rr.Scalars(s.rate_hz))
            self.rec.log(f"health/{msg.node}/{name}/dropped", rr.Scalars(float(s.dropped)))
        for name, value in sorted(msg.values.items()):
            self.rec.log(f"health/{msg.node}/value/{name}", rr.Scalars(value))
        extra = []
        if msg.values:
            extra.append(" · ".join(f"{name} {value:.3g}" for name, value in sorted(msg.values.items())))
        if msg.rejected:
            extra.append(f"rejected: {json.dumps(msg.rejected)}")
        if msg.last_error:
            extra.append(f"last error: {msg.last_error}")
        text = f"**{msg.node}** ({msg.service}) — {msg.state}, up {msg.uptime_s:.0f} s\n\n" + "\n".join(rows)
        if extra:
            text += "\n\n" + "\n\n".join(extra)
        self.rec.log(f"health/{msg.node}", rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN))

    def _event(self, stream: str, msg: EpisodeEvent) -> None:
        tags = f" [{', '.join(msg.tags)}]" if msg.tags else ""
        self.rec.log("recorder/events", rr.TextLog(f"{msg.kind} episode {msg.episode_index}{tags}"))


_HANDLERS = {
    Pose: RigView._pose,
    PointCloud: RigView._cloud,
    Image: RigView._image,
    GripperWidth: RigView._gripper,
    Imu: RigView._imu,
    TimeSync: RigView._sync,
    Health: RigView._health,
    EpisodeEvent: RigView._event,
}


def _reflectivity_colors(refl: np.ndarray) -> np.ndarray:
    r = refl.astype(np.float32) / 255.0
    return (np.stack([r, 1.0 - np.abs(r - 0.5) * 2, 1.0 - r], axis=1) * 255).astype(np.uint8)


def _height_colors(z: np.ndarray) -> np.ndarray:
    lo, hi = np.percentile(z, [2, 98]) if len(z) > 10 else (z.min(), z.max() + 1e-6)
    t = np.clip((z - lo) / max(hi - lo, 1e-6), 0, 1)
    return (np.stack([t, 0.4 + 0.4 * (1 - t), 1 - t], axis=1) * 255).astype(np.uint8)
