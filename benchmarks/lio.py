"""LIO benchmark: our LiDAR-inertial odometry against the LiDAR-only peers KISS-ICP and small_gicp on the
simulated rig's scenarios (full MID-360 density, ground truth from the world), in one invocation.

    python benchmarks/lio.py [--duration 60] [--seeds 0,1,2] [--scenarios room,white_wall,...] [--cache DIR]

Prints one JSON object per (scenario, method): ATE RMSE (evo, SE(3) Umeyama alignment; origin
alignment for the degenerate corridors), RPE per metre, final drift (origin-aligned), the drift over the
first 10 s of motion and the worst over any 10 s, CPU ms per scan (process time around the per-scan
call), the real-time factor (data duration / CPU time of the whole run) and, for ours, the quality
flags. Then one "ratio" object per scenario and seed: our ATE and CPU against the best peer and against
KISS-ICP. After the seeds of a scenario: one "worst_over_seeds" object per method (each metric's worst
value over the seeds; the ratio's too) and a "targets" object (issue 6's targets on those worst values,
true = met). Every method runs in its own process
(GenZ-ICP-style static state cannot leak; KISS-ICP's thread count is a process-wide static).

Sim data (0.3 s of CPU per simulated scan) is cached as .npz in --cache, keyed by scenario/seed/duration.
"""

from __future__ import annotations

import argparse
import copy
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

SCENARIOS = {  # our name → umi3d.sim scenario
    "room": "cup_saucer",
    "white_wall": "white_wall",
    "curtain": "curtain",
    "door": "cabinet_door",
    "corridor": "corridor",
    "wrist": "wrist_aggressive",
    # Not in the default list: the corridor walked with a 2 s stop every ~4 m (the capture protocol the
    # LIO README recommends for degenerate scenes).
    "corridor_paused": "corridor_paused",
}
DEFAULT_SCENARIOS = ("room", "white_wall", "curtain", "door", "corridor", "wrist")  # issue 6's six
DEGENERATE = {"corridor", "corridor_paused"}
METHODS = ("lio", "kiss_icp", "small_gicp")
SCAN_NS = 100_000_000


# ---- data ----------------------------------------------------------------------------------------------
def generate(scenario: str, duration_s: float, seed: int, cache: Path) -> Path:
    """Scans (per-point stamps), IMU in m/s² and the LiDAR's true poses, from the simulated world."""
    path = cache / f"lio_{scenario}_s{seed}_{duration_s:g}s.npz"
    if path.exists():
        return path
    from umi3d.sim import load_scenario

    world = load_scenario(SCENARIOS[scenario], seed, duration_s=duration_s)
    t0 = world.start_ns
    n_scans = int(duration_s * 1e9) // SCAN_NS
    xyz, offsets, counts = [], [], []
    for k in range(n_scans):
        start = t0 + k * SCAN_NS
        packets = world.lidar_packets(start, start + SCAN_NS)
        valid = packets.valid.reshape(-1)
        xyz.append(packets.xyz_m.reshape(-1, 3)[valid])
        offsets.append((packets.point_stamps_ns().reshape(-1)[valid] - start).astype(np.uint32))
        counts.append(int(valid.sum()))
    imu = world.imu_samples(t0, t0 + n_scans * SCAN_NS + 20_000_000)
    stamps = t0 + np.arange(n_scans) * SCAN_NS
    cache.mkdir(parents=True, exist_ok=True)
    np.savez(
        path, xyz=np.concatenate(xyz).astype(np.float32), offsets=np.concatenate(offsets),
        counts=np.array(counts), stamps=stamps, imu_t=imu.stamp_ns, gyro=imu.gyro_radps, acc=imu.acc_mps2,
        T_lidar_imu=world.truth.calibration.T_lidar_imu.matrix(),
        T_start=world.truth.T_world("lidar", stamps),
        T_mid=world.truth.T_world("lidar", stamps + SCAN_NS // 2),
        T_end=world.truth.T_world("lidar", stamps + SCAN_NS), duration_s=duration_s,
    )  # fmt: skip
    return path


def scans(data) -> list[tuple[int, np.ndarray, np.ndarray]]:  # type: ignore[no-untyped-def]
    out, at = [], 0
    for stamp, n in zip(data["stamps"], data["counts"]):
        out.append((int(stamp), data["xyz"][at : at + n].astype(np.float64), data["offsets"][at : at + n]))
        at += n
    return out


# ---- methods (each in its own process) -------------------------------------------------------------
def lio_steps(data, lio):  # type: ignore[no-untyped-def]
    """Feed our `lio` the cached data in arrival order; yield (estimate, CPU s of its step) per scan."""
    from schemas import Header, PointCloud
    from services.lio.core import Scan

    imu_t, gyro, acc = data["imu_t"], data["gyro"], data["acc"]
    j = 0
    for k, (stamp, xyz, off) in enumerate(scans(data)):
        cloud = PointCloud.from_arrays(Header(stamp_ns=stamp, seq=k), xyz, off, period_ns=SCAN_NS)
        scan = Scan.from_cloud(cloud)
        while j < len(imu_t) and imu_t[j] <= scan.end_ns + 5_000_000:  # what a live stream holds by then
            lio.add_imu(int(imu_t[j]), gyro[j], acc[j])
            j += 1
        t = time.process_time()
        est = lio.step(scan)
        yield est, time.process_time() - t


def new_lio(data):  # type: ignore[no-untyped-def]
    from services.lio.core import Lio, LioParams
    from umi3d.geometry import so3

    return Lio(LioParams(), so3.inv_T(data["T_lidar_imu"]))


def run_lio(data) -> dict:  # type: ignore[no-untyped-def]
    lio = new_lio(data)
    stamps, poses, cpu, flags = [], [], [], {}
    for est, cpu_s in lio_steps(data, lio):
        cpu.append(cpu_s)
        for f in est.quality.flags + (["zupt"] if lio.still else []):
            flags[f] = flags.get(f, 0) + 1
        if est.state is not None:
            stamps.append(est.stamp_ns), poses.append(est.state.T_world_lidar.tolist())
    # What `umi3d lio run` writes: the same poses with the drift the ZUPTs revealed taken out.
    offline = lio.drift.apply(np.array(stamps, np.int64), np.array(poses)).tolist()
    return {"stamps_ns": stamps, "poses": poses, "poses_offline": offline, "cpu_s": cpu, "time": "end",
            "flags": flags}  # fmt: skip


def run_kiss_icp(data) -> dict:  # type: ignore[no-untyped-def]
    from kiss_icp.config import KISSConfig
    from kiss_icp.kiss_icp import KissICP

    cfg = KISSConfig()
    cfg.data.max_range, cfg.data.min_range, cfg.data.deskew = 40.0, 0.3, True
    cfg.mapping.voxel_size = 0.25  # lio.md §4.3: its best setting for rooms
    cfg.registration.max_num_threads = 1
    odom = KissICP(cfg)
    stamps, poses, cpu = [], [], []
    for stamp, xyz, off in scans(data):
        t = time.process_time()
        odom.register_frame(xyz, off.astype(np.float64))
        cpu.append(time.process_time() - t)
        # With deskew the pose is the sensor's at the last point (stamps are min/max normalised).
        stamps.append(stamp + int(off.max())), poses.append(odom.last_pose.tolist())
    return {"stamps_ns": stamps, "poses": poses, "cpu_s": cpu, "time": "last_point"}


def run_small_gicp(data) -> dict:  # type: ignore[no-untyped-def]
    import small_gicp

    target = small_gicp.GaussianVoxelMap(0.5)
    target.set_lru(horizon=100, clear_cycle=10)
    T, dT = np.eye(4), np.eye(4)
    stamps, poses, cpu = [], [], []
    for stamp, xyz, _ in scans(data):
        t = time.process_time()
        src, _ = small_gicp.preprocess_points(xyz, 0.25, num_neighbors=10, num_threads=1)
        if target.size() == 0:
            target.insert(src)
        else:
            res = small_gicp.align(target, src, T @ dT, num_threads=1, max_correspondence_distance=1.0)
            dT, T = np.linalg.inv(T) @ res.T_target_source, res.T_target_source
            target.insert(src, T)
        cpu.append(time.process_time() - t)
        stamps.append(stamp + SCAN_NS // 2), poses.append(T.tolist())  # no deskew: a mid-scan pose
    return {"stamps_ns": stamps, "poses": poses, "cpu_s": cpu, "time": "mid"}


RUNNERS = {"lio": run_lio, "kiss_icp": run_kiss_icp, "small_gicp": run_small_gicp}


def worker(method: str, data_path: Path, out: Path) -> None:
    with np.load(data_path) as npz:
        data = {k: npz[k] for k in npz.files}  # an NpzFile decompresses on every access
    t_cpu, t_wall = time.process_time(), time.perf_counter()
    result = RUNNERS[method](data)
    result["total_cpu_s"], result["total_wall_s"] = time.process_time() - t_cpu, time.perf_counter() - t_wall
    out.write_text(json.dumps(result))


# ---- metrics ------------------------------------------------------------------------------------------
def truth_at(data, stamps_ns: np.ndarray) -> np.ndarray:  # type: ignore[no-untyped-def]
    from umi3d.geometry import so3

    knots = np.concatenate([data["stamps"], data["stamps"] + SCAN_NS // 2, data["stamps"] + SCAN_NS])
    T = np.concatenate([data["T_start"], data["T_mid"], data["T_end"]])
    order = np.argsort(knots, kind="stable")
    knots, T = knots[order], T[order]
    keep = np.r_[True, np.diff(knots) > 0]
    return so3.interpolate_poses(knots[keep], T[keep], stamps_ns)


def metrics(data, result: dict, degenerate: bool) -> dict:  # type: ignore[no-untyped-def]
    from evo.core import metrics as em
    from evo.core.trajectory import PoseTrajectory3D

    t = np.array(result["stamps_ns"], np.int64)
    est = np.array(result["poses"])
    gt = truth_at(data, t)
    secs = (t - t[0]) * 1e-9
    ref_traj = PoseTrajectory3D(poses_se3=list(gt), timestamps=secs)
    est_traj = PoseTrajectory3D(poses_se3=list(est), timestamps=secs)
    aligned = copy.deepcopy(est_traj)
    if degenerate:
        aligned.align_origin(ref_traj)
    else:
        aligned.align(ref_traj, correct_scale=False)
    S = em.StatisticsType
    ape = em.APE(em.PoseRelation.translation_part)
    ape.process_data((ref_traj, aligned))
    ape_rot = em.APE(em.PoseRelation.rotation_angle_deg)
    ape_rot.process_data((ref_traj, aligned))
    origin = copy.deepcopy(est_traj)
    origin.align_origin(ref_traj)
    final = float(np.linalg.norm(origin.positions_xyz[-1] - ref_traj.positions_xyz[-1]))
    out = {
        "ate_rmse_m": float(ape.get_statistic(S.rmse)),
        "ate_alignment": "origin" if degenerate else "se3",
        "ate_rot_rmse_deg": float(ape_rot.get_statistic(S.rmse)),
        "final_drift_m": final,
        "path_m": float(ref_traj.path_length),
    }
    try:
        rpe = em.RPE(em.PoseRelation.translation_part, delta=1.0, delta_unit=em.Unit.meters, all_pairs=True)
        rpe.process_data((ref_traj, est_traj))
        out["rpe_rmse_m_per_m"] = float(rpe.get_statistic(S.rmse))
    except Exception as e:  # too short a path for 1 m segments
        out["rpe_rmse_m_per_m"] = None
        out["rpe_note"] = str(e)[:80]
    # Worst drift over any 10 s window (relative translation error, 100 frames at 10 Hz).
    frames = min(100, len(t) - 1)
    rpe10 = em.RPE(em.PoseRelation.translation_part, delta=frames, delta_unit=em.Unit.frames, all_pairs=True)
    rpe10.process_data((ref_traj, est_traj))
    out["drift_10s_max_m"] = float(rpe10.get_statistic(S.max))
    # Drift over the first 10 s of motion (from the first pose moving faster than 5 cm/s), origin
    # alignment there: what a degenerate stretch costs before anything accumulated.
    speed = np.linalg.norm(np.gradient(gt[:, :3, 3], secs, axis=0), axis=1)
    start = int(np.argmax(speed > 0.05))
    end = int(np.searchsorted(secs, secs[start] + 10.0))
    if speed.max() > 0.05 and end < len(t):
        rel_gt = np.linalg.inv(gt[start]) @ gt[end]
        rel_est = np.linalg.inv(est[start]) @ est[end]
        out["drift_first_10s_m"] = float(np.linalg.norm(rel_est[:3, 3] - rel_gt[:3, 3]))
    cpu = np.array(result["cpu_s"][1:])  # the first scan only builds the map
    out["cpu_ms_per_scan"] = float(1000 * cpu.mean())
    out["cpu_ms_p95"] = float(1000 * np.percentile(cpu, 95))
    out["realtime_factor"] = float(data["duration_s"]) / max(result["total_cpu_s"], 1e-9)
    out["poses"] = len(t)
    return out


# Worst case over seeds: the larger the worse, except the real-time factor.
WORST_MAX = ("ate_rmse_m", "ate_rot_rmse_deg", "rpe_rmse_m_per_m", "final_drift_m", "drift_10s_max_m",
             "drift_first_10s_m", "cpu_ms_per_scan", "cpu_ms_p95")  # fmt: skip
TARGET_ATE_M, TARGET_ATE_VS_PEER, TARGET_DRIFT_10S_M, TARGET_RTF = 0.01, 0.5, 0.2, 5.0


def run_method(method: str, data_path: Path) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "result.json"
        cmd = [sys.executable, __file__, "--worker", method, str(data_path), str(out)]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            return {"error": done.stderr[-2000:]}
        return json.loads(out.read_text())


def ratio_row(scenario: str, seed: int, rows: dict) -> dict | None:
    peers = [rows[m] for m in ("kiss_icp", "small_gicp") if m in rows]
    if "lio" not in rows or not peers:
        return None
    best = min(peers, key=lambda r: r["ate_rmse_m"])
    ratio = {
        "scenario": scenario,
        "seed": seed,
        "method": "ratio",
        "best_peer": best["method"],
        "ate_vs_best_peer": rows["lio"]["ate_rmse_m"] / max(best["ate_rmse_m"], 1e-12),
    }
    if "lio_offline" in rows:
        ratio["offline_ate_vs_best_peer"] = rows["lio_offline"]["ate_rmse_m"] / max(best["ate_rmse_m"], 1e-12)
    if "kiss_icp" in rows:
        ratio["cpu_vs_kiss_icp"] = rows["lio"]["cpu_ms_per_scan"] / rows["kiss_icp"]["cpu_ms_per_scan"]
    return ratio


def worst_rows(scenario: str, per_seed: list[dict]) -> list[dict]:
    """Per method the worst value of every metric over the seeds, then ours against the targets."""
    out = []
    seeds = [r["seed"] for r in per_seed if r["method"] == "ratio"] or sorted({r["seed"] for r in per_seed})
    for method in [*METHODS, "lio_offline", "ratio"]:
        rows = [r for r in per_seed if r["method"] == method and "error" not in r]
        if not rows:
            continue
        worst = {"scenario": scenario, "method": method, "worst_over_seeds": seeds}
        if method == "ratio":
            for key in ("ate_vs_best_peer", "offline_ate_vs_best_peer", "cpu_vs_kiss_icp"):
                if all(key in r for r in rows):
                    worst[key] = max(r[key] for r in rows)
        else:
            for key in WORST_MAX:
                values = [r[key] for r in rows if r.get(key) is not None]
                if values:
                    worst[key] = max(values)
            worst["realtime_factor"] = min(r["realtime_factor"] for r in rows)
        out.append(worst)
    ours = next((r for r in out if r["method"] == "lio"), None)
    ratio = next((r for r in out if r["method"] == "ratio"), None)
    if ours is not None:
        targets = {"scenario": scenario, "method": "targets"}
        if scenario in DEGENERATE:
            targets["drift_first_10s_le_0.2m"] = ours.get("drift_first_10s_m", np.inf) <= TARGET_DRIFT_10S_M
            targets["drift_10s_max_le_0.2m"] = ours["drift_10s_max_m"] <= TARGET_DRIFT_10S_M
            offline = next((r for r in out if r["method"] == "lio_offline"), None)
            if offline is not None:
                targets["offline_drift_10s_max_le_0.2m"] = offline["drift_10s_max_m"] <= TARGET_DRIFT_10S_M
        else:
            targets["ate_le_1cm"] = ours["ate_rmse_m"] <= TARGET_ATE_M
            if ratio is not None:
                targets["ate_le_half_best_peer"] = ratio["ate_vs_best_peer"] <= TARGET_ATE_VS_PEER
        if ratio is not None and "cpu_vs_kiss_icp" in ratio:
            targets["cpu_le_kiss_icp"] = ratio["cpu_vs_kiss_icp"] <= 1.0
        targets["realtime_factor_ge_5"] = ours["realtime_factor"] >= TARGET_RTF
        out.append(targets)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=60.0, help="seconds of each scenario")
    known = ", ".join(SCENARIOS)
    ap.add_argument("--scenarios", default=",".join(DEFAULT_SCENARIOS), help=f"comma list of {known}")
    ap.add_argument("--methods", default=",".join(METHODS), help=f"comma list of {', '.join(METHODS)}")
    ap.add_argument("--seeds", default="0,1,2", help="comma list of sim seeds; the worst case is reported")
    ap.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "umi3d_bench_cache")
    ap.add_argument("--worker", nargs=3, metavar=("METHOD", "DATA", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        worker(args.worker[0], Path(args.worker[1]), Path(args.worker[2]))
        return 0
    seeds = [int(s) for s in args.seeds.split(",")]
    unknown = [m for m in args.methods.split(",") if m not in RUNNERS]
    if unknown:
        raise SystemExit(f"unknown method {unknown[0]!r}; known: {', '.join(RUNNERS)}")
    for scenario in args.scenarios.split(","):
        if scenario not in SCENARIOS:
            raise SystemExit(f"unknown scenario {scenario!r}; known: {', '.join(SCENARIOS)}")
        per_seed: list[dict] = []
        for seed in seeds:
            data_path = generate(scenario, args.duration, seed, args.cache)
            with np.load(data_path) as npz:
                data = {k: npz[k] for k in npz.files}
            rows = {}
            for method in args.methods.split(","):
                result = run_method(method, data_path)
                if "error" in result:
                    row = {"scenario": scenario, "seed": seed, "method": method, "error": result["error"]}
                    print(json.dumps(row), flush=True)
                    continue
                row = {"scenario": scenario, "sim": SCENARIOS[scenario], "seed": seed, "method": method,
                       "points_per_scan": float(np.mean(data["counts"])), "pose_time": result["time"],
                       **metrics(data, result, scenario in DEGENERATE)}  # fmt: skip
                if "flags" in result:
                    row["flags"] = result["flags"]
                rows[method] = row
                per_seed.append(row)
                print(json.dumps(row), flush=True)
                if "poses_offline" in result:  # ours as `umi3d lio run` writes it (same run, same CPU)
                    offline = {**result, "poses": result["poses_offline"]}
                    off = {**row, "method": f"{method}_offline"}
                    off.update(metrics(data, offline, scenario in DEGENERATE))
                    rows[off["method"]] = off
                    per_seed.append(off)
                    print(json.dumps(off), flush=True)
            ratio = ratio_row(scenario, seed, rows)
            if ratio is not None:
                per_seed.append(ratio)
                print(json.dumps(ratio), flush=True)
        for row in worst_rows(scenario, per_seed):
            print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
