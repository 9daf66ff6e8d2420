"""`umi3d lio run`: recorded episodes → trajectories, deterministic and as fast as the CPU allows.

    umi3d lio run EPISODE.mcap --out DIR
    umi3d lio run SESSION_DIR --out DIR --jobs 4        # every *.mcap, in parallel, past failures

Writes per episode: trajectory.tum (LiDAR poses at scan ends), camera_trajectory.csv (UMI columns, one
row per image at its mid-exposure time), tcp_trajectory.tum (the TCP at the images that are not lost),
quality.csv (flags per scan) and summary.json. The same input
gives byte-identical files; timings are printed, never written.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import traceback
from collections import deque
from pathlib import Path

import numpy as np
import yaml

from schemas import PoseQuality, RigCalibration
from services.lio.core import Lio, LioParams, Scan
from services.lio.core.imu_init import ImuInitError
from services.lio.core.trajectory import imu_to_frames
from services.lio.outputs import LOST_FLAGS, write_camera_csv, write_quality_csv, write_tum
from umi3d.runtime.workers import episode_pool

STREAMS = {"cloud": "lidar/cloud", "imu": "lidar/imu", "image": "camera/image"}


class EpisodeError(RuntimeError):
    """An episode that cannot produce a trajectory (reason in the message)."""


def run_episode(
    path: Path,
    out: Path,
    params: LioParams,
    rig: RigCalibration | None = None,
    use_imu: bool | None = None,
    streams: dict[str, str] | None = None,
) -> dict:
    """Process one MCAP episode; returns the summary (also written to out/summary.json)."""
    from services.recorder import channels
    from services.recorder.reader import EpisodeReader

    streams = {**STREAMS, **(streams or {})}
    with EpisodeReader(path) as ep:
        rig = rig or ep.rig() or RigCalibration()
        have = ep.streams
        if streams["cloud"] not in have:
            raise EpisodeError(f"{path.name}: no {streams['cloud']} stream (has {sorted(have)})")
        imu_ok = streams["imu"] in have
        use_imu = imu_ok if use_imu is None else use_imu
        if use_imu and not imu_ok:
            raise EpisodeError(f"{path.name}: no {streams['imu']} stream; use --no-imu for LiDAR-only")
        wanted = [streams["cloud"]] + ([streams["imu"]] if use_imu else [])
        wanted += [streams["image"]] if streams["image"] in have else []
        frames = imu_to_frames(rig)
        lio = Lio(params, frames["lidar"], use_imu=use_imu)
        pending: deque[Scan] = deque()
        scan_t, qualities, image_ns = [], [], []
        longest_walk_s = 0.0  # dead reckoning along a direction the LiDAR cannot see, since the last rest
        counts = {"scans": 0, "imu": 0, "images": 0, "scans_unprocessed": 0}

        def step(scan: Scan) -> None:
            nonlocal longest_walk_s
            est = lio.step(scan)
            scan_t.append(est.stamp_ns), qualities.append(est.quality)
            longest_walk_s = max(longest_walk_s, lio.unobserved.walked_s(est.stamp_ns))

        try:
            for stream, sid, codec_name, message in ep.raw_messages(wanted):
                if stream == streams["image"]:  # only the stamp matters: skip decoding pixels
                    image_ns.append(message.log_time - rig.camera_time_offset_ns)
                    counts["images"] += 1
                    continue
                msg = channels.decode(codec_name, sid, message.data)
                if stream == streams["imu"]:
                    lio.add_imu(msg.stamp_ns, msg.gyro, msg.acc)
                    counts["imu"] += 1
                else:
                    pending.append(Scan.from_cloud(msg))
                    counts["scans"] += 1
                # A scan waits until the IMU covers its end (the stream is in stamp order, scans are
                # stamped at their start).
                while pending and lio.ready_for(pending[0]):
                    step(pending.popleft())
        except ImuInitError as e:
            raise EpisodeError(f"{path.name}: {e}") from None
        counts["scans_unprocessed"] = len(pending)  # the IMU stopped before these ended

    if lio.x is None:
        raise EpisodeError(f"{path.name}: never initialised ({counts})")
    out.mkdir(parents=True, exist_ok=True)
    tracked = [i for i, q in enumerate(qualities) if "initialising" not in q.flags]
    t_scan = np.array([scan_t[i] for i in tracked], np.int64)

    def world(frame: str, t_ns: np.ndarray) -> np.ndarray:
        # Offline we may look back: the axial drift each ZUPT revealed is taken out (core/drift.py).
        T = lio.trajectory.T_world(frames[frame], t_ns)
        return lio.drift.apply(t_ns, T) if params.remove_zupt_drift else T

    write_tum(out / "trajectory.tum", t_scan, world("lidar", t_scan))
    write_quality_csv(out / "quality.csv", scan_t, qualities)
    # Camera rows: every image at its own time (or every scan end if the episode has no images).
    t_cam = np.array(image_ns if image_ns else t_scan, np.int64)
    T_cam = world("camera", t_cam) if len(t_cam) else np.zeros((0, 4, 4))
    lost, initialised = _camera_flags(t_cam, np.array(scan_t, np.int64), qualities, lio)
    write_camera_csv(out / "camera_trajectory.csv", t_cam, T_cam, lost, initialised)
    # The TCP at the same (trustworthy) image times, for the dataset's end-effector poses.
    ok = ~lost
    write_tum(out / "tcp_trajectory.tum", t_cam[ok], world("tcp", t_cam[ok]))
    flags: dict[str, int] = {}
    for q in qualities:
        for f in q.flags:
            flags[f] = flags.get(f, 0) + 1
    init = lio.init_report
    summary = {
        "episode": path.name,
        "mode": "lio" if use_imu else "lidar_only",
        "counts": counts,
        "flags": dict(sorted(flags.items())),
        "camera_rows": len(t_cam),
        "camera_rows_lost": int(lost.sum()),
        "zupt_drift_ramps": len(lio.drift.ramps) if params.remove_zupt_drift else 0,
        # The longest walk along an unobserved direction without a rest: its drift grows with this
        # (services/lio/README.md, "Capturing in a degenerate scene").
        "longest_unobserved_walk_s": round(longest_walk_s, 2),
        "imu_init": None
        if init is None
        else {
            "mean_acc_norm_m_s2": round(init.mean_acc_norm_m_s2, 6),
            "acc_std_m_s2": round(init.acc_std_m_s2, 6),
            "gyro_bias_rad_s": [round(float(v), 7) for v in init.gyro_bias],
            "samples": init.n_samples,
        },
        "path_length_m": float(
            np.sum(np.linalg.norm(np.diff(world("lidar", t_scan)[:, :3, 3], axis=0), axis=1))
        )
        if len(t_scan) > 1
        else 0.0,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def _camera_flags(t_cam: np.ndarray, t_scan: np.ndarray, qualities: list[PoseQuality], lio: Lio):
    """Per camera row: lost (no trustworthy pose) and whether the estimator had initialised."""
    lost = np.ones(len(t_cam), bool)
    initialised = np.zeros(len(t_cam), bool)
    if len(t_scan) == 0 or lio.x is None:
        return lost, initialised
    # The scan whose end is the first at or after the image decides its quality.
    k = np.minimum(np.searchsorted(t_scan, t_cam), len(t_scan) - 1)
    bad = np.array([bool(LOST_FLAGS & set(q.flags)) for q in qualities])
    covered = lio.trajectory.covers(t_cam)
    lost = bad[k] | ~covered
    initialised = t_cam >= lio.trajectory.span_ns[0]
    return lost, initialised


def _worker(args: tuple) -> tuple[str, dict | None, str | None, float]:
    path, out, params, rig, use_imu = args
    t0 = time.process_time()
    try:
        return path.name, run_episode(path, out, params, rig, use_imu), None, time.process_time() - t0
    except EpisodeError as e:
        return path.name, None, str(e), time.process_time() - t0
    except Exception as e:  # keep going with the other episodes, but say exactly what broke
        return path.name, None, f"{path.name}: {e!r}\n{traceback.format_exc()}", time.process_time() - t0


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(
        prog="umi3d lio", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="process an episode (.mcap) or every episode of a session folder")
    r.add_argument("input", type=Path)
    r.add_argument(
        "--out", type=Path, required=True, help="output folder (one subfolder per episode for a session)"
    )
    r.add_argument("--jobs", type=int, default=1, help="episodes processed in parallel")
    r.add_argument("--params", type=Path, help="YAML of LioParams overrides")
    r.add_argument("--rig", type=Path, help="rig calibration YAML (default: the one stored in the episode)")
    r.add_argument("--no-imu", action="store_true", help="LiDAR-only odometry (constant-velocity prior)")
    args = ap.parse_args(argv)
    params = (
        LioParams.model_validate(yaml.safe_load(args.params.read_text()) or {})
        if args.params
        else LioParams()
    )
    rig = RigCalibration.load(args.rig) if args.rig else None
    use_imu = False if args.no_imu else None
    if args.input.is_dir():
        episodes = sorted(args.input.glob("*.mcap"))
        if not episodes:
            print(f"umi3d lio: no .mcap files in {args.input}", file=sys.stderr)
            return 2
        jobs = [(p, args.out / p.stem, params, rig, use_imu) for p in episodes]
    elif args.input.is_file():
        jobs = [(args.input, args.out, params, rig, use_imu)]
    else:
        print(f"umi3d lio: {args.input} does not exist", file=sys.stderr)
        return 2
    wall = time.perf_counter()
    failed = 0
    if args.jobs > 1 and len(jobs) > 1:
        with episode_pool(args.jobs) as pool:
            results = list(pool.map(_worker, jobs))
    else:
        results = [_worker(j) for j in jobs]
    for name, summary, error, cpu_s in results:
        if error:
            failed += 1
            print(f"FAILED {error}", file=sys.stderr)
        else:
            n = summary["counts"]["scans"]
            print(
                f"ok     {name}: {n} scans, {cpu_s:.1f} s CPU ({1000 * cpu_s / max(n, 1):.1f} ms/scan), "
                f"flags {summary['flags']}, camera rows {summary['camera_rows']} "
                f"({summary['camera_rows_lost']} lost)"
            )
    print(f"{len(jobs) - failed}/{len(jobs)} episodes in {time.perf_counter() - wall:.1f} s", file=sys.stderr)
    return 1 if failed else 0
