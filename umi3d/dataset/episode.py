"""One recorded episode → a fragment: per-image poses, measured gripper widths, encoded 224² frames.

    frames   read every image of the episode, in time order; its stamp is the middle of its exposure
    markers  finger-marker width per frame (UMI's rule), short gaps interpolated, long ones flagged
    poses    camera and TCP pose at each image's time from the offline LIO (task episodes only)
    images   the shared transform to 224×224, JPEG-XL encoded here so workers share the cost
    rules    which frame runs become dataset episodes, and why

A fragment is a folder written as `<name>.tmp` and renamed when complete: `arrays.npz`, `rgb.bin`
(concatenated JPEG-XL frames, offsets in the npz) and `report.json`. Nothing here reads the gripper
range; widths stay "measured" until the session's calibration is known (see `batch.py`).
"""

from __future__ import annotations

import itertools
import json
import shutil
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np

from schemas import Image, RigCalibration
from umi3d.dataset.aruco import MarkerDetector
from umi3d.dataset.config import PackageConfig
from umi3d.dataset.gripper import fill_gaps, measured_width
from umi3d.dataset.image_transform import ImageTransform, to_rgb  # to_rgb: re-exported
from umi3d.dataset.jpegxl import JpegXl
from umi3d.dataset.poses import lio_poses
from umi3d.dataset.rules import decide

GRIPPER_CALIBRATION = "gripper_calibration"  # the recorder's tag for calibration episodes
# The LIO's image stamps carry 6 decimals of seconds: they must match ours to well within 1 µs.
STAMP_MATCH_NS = 1_000


FRAME_BATCH = 32


class EpisodeError(RuntimeError):
    """An episode that cannot be packaged (reason in the message)."""


class FrameWork:
    """One image → (stamp, measured gripper width, encoded 224² frame or None); safe to call from threads."""

    def __init__(self, rig: RigCalibration, config: PackageConfig, encode: bool):
        self.rig, self.config, self.encode = rig, config, encode
        self.transform = ImageTransform.from_intrinsics(
            rig.camera, config.image.out_hw, config.image.crop_ratio
        )
        self.mask = None
        if config.image.mask is not None:
            self.mask = cv2.imread(str(config.image.mask), cv2.IMREAD_GRAYSCALE) > 0
        self.codec = JpegXl(level=config.image.compression_level)
        self._local = threading.local()  # one ArUco detector per thread

    def detector(self) -> MarkerDetector:
        if not hasattr(self._local, "detector"):
            g, m = self.rig.gripper, self.config.markers
            self._local.detector = MarkerDetector(
                self.rig.camera, {g.left_marker_id: g.marker_size_m, g.right_marker_id: g.marker_size_m},
                m.dictionary, m.window, m.view_scale, m.roi,
            )  # fmt: skip
        return self._local.detector

    def __call__(self, msg: Image) -> tuple[int, float, bytes | None]:
        rgb = to_rgb(msg)
        cam = self.rig.camera
        if rgb.shape[:2] != (cam.height, cam.width):
            raise EpisodeError(
                f"{rgb.shape[1]}×{rgb.shape[0]} images, the rig calibration is for {cam.width}×{cam.height}"
            )
        g, m = self.rig.gripper, self.config.markers
        markers = self.detector().detect(rgb)
        width = measured_width(
            markers, g.left_marker_id, g.right_marker_id, m.nominal_z_m, m.z_tolerance_m, m.depth
        )
        encoded = self.codec.encode(self.transform(rgb, self.mask)[None]) if self.encode else None
        return msg.stamp_ns, width, encoded


def process_episode(
    mcap: Path,
    fragment: Path,
    config: PackageConfig,
    rig_override: RigCalibration | None = None,
    lio_reuse_dirs: tuple[Path, ...] = (),
    threads: int = 2,
) -> dict:
    """Write the fragment of one episode; returns its report (also `fragment/report.json`)."""
    from services.recorder.reader import EpisodeReader

    t0 = time.perf_counter()
    tmp = fragment.with_name(fragment.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    with EpisodeReader(mcap) as ep:
        rig = rig_override or ep.rig()
        if rig is None:
            raise EpisodeError(f"{mcap.name}: no rig calibration stored in the episode; pass --rig")
        tags = ep.tags()
        if config.image_stream not in ep.streams:
            raise EpisodeError(f"{mcap.name}: no {config.image_stream} stream (has {sorted(ep.streams)})")
        kind = "gripper_calibration" if GRIPPER_CALIBRATION in tags else "task"
        frames = FrameWork(rig, config, encode=kind == "task")
        stamps, widths, offsets = [], [], [0]
        messages = (rec.msg for rec in ep.records([config.image_stream]))
        with open(tmp / "rgb.bin", "wb") as rgb_file, ThreadPoolExecutor(threads) as pool:
            # Decoding, detection and encoding release the GIL: frames of a batch run in parallel.
            while batch := list(itertools.islice(messages, FRAME_BATCH)):
                for stamp, width, encoded in pool.map(frames, batch):
                    stamps.append(stamp), widths.append(width)
                    if encoded is not None:
                        rgb_file.write(encoded)
                        offsets.append(rgb_file.tell())
    stamps_ns = np.asarray(stamps, np.int64)
    measured = np.asarray(widths, float)
    if len(stamps_ns) and np.any(np.diff(stamps_ns) <= 0):
        raise EpisodeError(f"{mcap.name}: image stamps are not strictly increasing")
    filled, long_gap = fill_gaps(stamps_ns, measured, int(config.rules.max_width_gap_s * 1e9))
    arrays = {
        "stamps_ns": stamps_ns,
        "measured_width_m": measured,
        "filled_width_m": filled,
        "long_gap": long_gap,
    }
    report: dict = {"episode": mcap.name, "kind": kind, "tags": tags, "frames": len(stamps_ns)}
    report["duration_s"] = float((stamps_ns[-1] - stamps_ns[0]) / 1e9) if len(stamps_ns) > 1 else 0.0
    if kind == "task":
        poses = lio_poses(mcap, fragment.parent.parent / "lio" / mcap.stem, rig, config.lio_params,
                          rig_override, lio_reuse_dirs)  # fmt: skip
        if len(poses.stamps_ns) != len(stamps_ns):
            raise EpisodeError(f"{mcap.name}: LIO posed {len(poses.stamps_ns)} images of {len(stamps_ns)}")
        lag = np.abs(poses.stamps_ns - (stamps_ns - rig.camera_time_offset_ns))
        if len(lag) and lag.max() > STAMP_MATCH_NS:
            raise EpisodeError(f"{mcap.name}: LIO image times differ from the images' by {lag.max()} ns")
        decision = decide(config.rules, poses.pose_ok, np.isfinite(measured), long_gap)
        arrays |= {
            "T_world_camera": poses.T_world_camera,
            "T_world_tcp": poses.T_world_tcp,
            "pose_ok": poses.pose_ok,
            "rgb_offsets": np.asarray(offsets, np.int64),
        }
        if "range" in config.extras:
            arrays["range_mm"] = _range_images(mcap, poses, rig, frames.transform)
        report["lio_reused"] = poses.reused
        lio_summary = poses.folder / "summary.json"
        if lio_summary.exists():  # the LIO's per-scan flag counts (degenerate, few_points, ...)
            lio = json.loads(lio_summary.read_text())
            report["lio_flags"] = lio.get("flags", {})
            # How long the rig walked without a rest along a direction the LiDAR cannot see: the drift
            # there grows with it (None from an LIO run older than the field).
            report["lio_longest_unobserved_walk_s"] = lio.get("longest_unobserved_walk_s")
        report["decision"] = decision.model_dump(mode="json")
    np.savez(tmp / "arrays.npz", **arrays)
    (tmp / "report.json").write_text(json.dumps(report, indent=2, sort_keys=True) + "\n")
    shutil.rmtree(fragment, ignore_errors=True)
    tmp.rename(fragment)
    return report | {"wall_s": time.perf_counter() - t0}


def _range_images(mcap: Path, poses, rig: RigCalibration, transform: ImageTransform) -> np.ndarray:
    from services.lio.outputs import read_tum
    from services.recorder.reader import EpisodeReader
    from umi3d.dataset.depth import range_images
    from umi3d.geometry.camera import KannalaBrandt

    t_pts, xyz = [], []
    with EpisodeReader(mcap) as ep:
        for rec in ep.records(["lidar/cloud"]):
            t_pts.append(rec.msg.point_stamps_ns()), xyz.append(rec.msg.xyz)
    t = np.concatenate(t_pts) if t_pts else np.zeros(0, np.int64)
    order = np.argsort(t, kind="stable")
    p = np.concatenate(xyz)[order] if xyz else np.zeros((0, 3), np.float32)
    traj_ns, T_world_lidar = read_tum(poses.folder / "trajectory.tum")
    lens = KannalaBrandt.from_intrinsics(rig.camera)
    return range_images(
        poses.stamps_ns, poses.T_world_camera, t[order], p, traj_ns, T_world_lidar, lens, transform
    )


def load_fragment(fragment: Path) -> tuple[dict, dict[str, np.ndarray]]:
    report = json.loads((fragment / "report.json").read_text())
    with np.load(fragment / "arrays.npz") as z:
        arrays = {k: z[k] for k in z.files}
    return report, arrays


def fragment_frames(fragment: Path, offsets: np.ndarray, start: int, end: int) -> list[bytes]:
    """The encoded 224² frames [start, end) of a fragment."""
    with open(fragment / "rgb.bin", "rb") as f:
        f.seek(int(offsets[start]))
        blob = f.read(int(offsets[end] - offsets[start]))
    base = int(offsets[start])
    return [blob[int(offsets[i]) - base : int(offsets[i + 1]) - base] for i in range(start, end)]
