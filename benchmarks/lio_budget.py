"""Where our LIO's axial drift comes from in the sim corridor: the world-frame acceleration error along the
corridor's axis, split with the sim's truth into the parts the filter's attitude, acc bias and gravity
give it, and the axial velocity error it integrates to.

    python benchmarks/lio_budget.py [--scenario corridor] [--seeds 0,1] [--bin 3] [--cache DIR]

Along the axis only the IMU holds the pose, so the drift over any 10 s is the integral of this velocity
error, and the velocity error is the integral of the acceleration error since the last rest (a ZUPT
resets it, or not: `zupt_true_v` is the true speed the last ZUPT scan of each rest zeroed). The parts:

    attitude  (A R̂ − R) f        the filter's attitude against the truth's, on the true specific force
    bias      A R̂ (b_a − b̂_a)    the true acc bias (from the twin's IMU model) against the estimate
    gravity   A ĝ − g            the estimated gravity against the truth's

with A the rotation that aligns the estimate's world to the truth's at the first pose (origin alignment,
as the corridor's metrics use). A static start cannot tell tilt from bias, so the bias and gravity parts
are each large (tens of mm/s²) and cancel; their sum with the attitude part is what drifts.

Prints one JSON object per time bin, one per stretch of motion between rests, and one with the worst
10 s each part alone would drift (dead reckoning along the axis, the velocity zeroed at every rest),
beside the filter's own worst 10 s of axial error.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import lio as lio_bench  # noqa: E402  (benchmarks/lio.py: cached sim data, scans)


def run(data) -> tuple[list, object]:  # type: ignore[no-untyped-def]
    """Our LIO over the cached data; (per-scan (stamp, state, still), the Lio for its trajectory)."""
    lio = lio_bench.new_lio(data)
    states = [(est.stamp_ns, est.state, lio.still) for est, _ in lio_bench.lio_steps(data, lio)]
    return [s for s in states if s[1] is not None], lio


def rests(still: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) index of every run of True."""
    edges = np.flatnonzero(np.diff(np.r_[0, still.astype(int), 0]))
    return list(zip(edges[::2], edges[1::2] - 1))


def budget(scenario: str, seed: int, duration_s: float, cache: Path, bin_s: float) -> list[dict]:
    from umi3d.sim import load_scenario

    path = lio_bench.generate(scenario, duration_s, seed, cache)
    with np.load(path) as npz:
        data = {k: npz[k] for k in npz.files}
    states, lio = run(data)
    world = load_scenario(lio_bench.SCENARIOS[scenario], seed, duration_s=duration_s)
    imu = world.imu

    # The filter's IMU-rate trajectory, at the twin's IMU sample times (where truth is exact).
    t = lio.trajectory.stamps_ns()
    on_sample = (t - imu.start_ns) % imu.period_ns == 0
    t = t[on_sample]
    R_est = lio.trajectory.T_world_imu(t)[:, :3, :3]
    k = (t - imu.start_ns) // imu.period_ns
    _, f_true = imu.exact(k)
    b_acc = imu.bias(k)[:, 3:]
    R_true = world.truth.T_world("imu", t)[:, :3, :3]
    stamps = np.array([s for s, _, _ in states])
    at = np.clip(np.searchsorted(stamps, t), 0, len(states) - 1)  # the scan each sample belongs to
    ba = np.array([states[i][1].ba for i in at])
    g = np.array([states[i][1].g for i in at])

    A = R_true[0] @ R_est[0].T
    # The corridor's axis: the main horizontal direction of the true walk.
    p = world.truth.T_world("imu", stamps)[:, :3, 3]
    d = p[:, :2] - p[:, :2].mean(0)
    axis = np.r_[np.linalg.svd(d, full_matrices=False)[2][0], 0.0]
    AR = np.einsum("ij,njk->nik", A, R_est)
    parts = {
        "attitude": np.einsum("nij,nj->ni", AR - R_true, f_true) @ axis,
        "bias": np.einsum("nij,nj->ni", AR, b_acc - ba) @ axis,
        "gravity": (g @ A.T - np.array([0.0, 0.0, -9.80665])) @ axis,
    }
    total = sum(parts.values())
    v_true = world.timeline.trajectory.state(world.seconds(stamps)).v @ axis
    v_err = np.array([A @ s.v for _, s, _ in states]) @ axis - v_true
    still = np.array([s for _, _, s in states])

    sec = (t - t[0]) * 1e-9
    scan_sec = (stamps - t[0]) * 1e-9
    out = []
    for t0 in np.arange(0.0, sec[-1], bin_s):
        m = (sec >= t0) & (sec < t0 + bin_s)
        ms = (scan_sec >= t0) & (scan_sec < t0 + bin_s)
        if not m.any() or not ms.any():
            continue
        row = {"scenario": scenario, "seed": seed, "bin_s": [round(t0, 1), round(t0 + bin_s, 1)]}
        row.update({f"{name}_mm_s2": round(1e3 * float(v[m].mean()), 2) for name, v in parts.items()})
        row["total_mm_s2"] = round(1e3 * float(total[m].mean()), 2)
        row["v_err_end_mm_s"] = round(1e3 * float(v_err[ms][-1]), 1)
        row["rest_fraction"] = round(float(still[ms].mean()), 2)
        out.append(row)
    spans = rests(still)
    for (_, end_a), (start_b, _) in zip(spans, spans[1:] + [(len(states), None)]):
        stop = min(start_b, len(states) - 1)
        m = (t > stamps[end_a]) & (t <= stamps[stop])
        out.append({
            "scenario": scenario, "seed": seed,
            "stretch_s": [round(float(scan_sec[end_a]), 1), round(float(scan_sec[stop]), 1)],
            "zupt_true_v_mm_s": round(1e3 * float(v_true[end_a]), 1),
            "mean_total_mm_s2": round(1e3 * float(total[m].mean()), 2) if m.any() else None,
            "v_err_start_mm_s": round(1e3 * float(v_err[min(end_a + 1, stop)]), 1),
            "v_err_end_mm_s": round(1e3 * float(v_err[stop]), 1),
        })  # fmt: skip
    # What each part alone would drift: dead reckoning along the axis, the velocity zeroed at every rest.
    in_rest = still[at]
    p_err = (np.array([A @ s.p for _, s, _ in states]) - p) @ axis
    # (bias and gravity alone are tens of mm/s² that cancel: only their sum means something.)
    worst = {"attitude": worst_10s(sec, dead_reckoned(sec, parts["attitude"], in_rest))}
    worst["bias_and_gravity"] = worst_10s(sec, dead_reckoned(sec, parts["bias"] + parts["gravity"], in_rest))
    worst["total"] = worst_10s(sec, dead_reckoned(sec, total, in_rest))
    worst["filter_axial_error"] = worst_10s(scan_sec, p_err)
    rounded = {k: round(w, 3) for k, w in worst.items()}
    out.append({"scenario": scenario, "seed": seed, "worst_10s_m": rounded})
    return out


def dead_reckoned(sec: np.ndarray, a: np.ndarray, in_rest: np.ndarray) -> np.ndarray:
    """Position from integrating the acceleration `a`, with the velocity held at 0 through every rest."""
    dt = np.diff(sec, prepend=sec[0])
    v = np.zeros_like(a)
    for k in range(1, len(a)):
        v[k] = 0.0 if in_rest[k] else v[k - 1] + 0.5 * (a[k] + a[k - 1]) * dt[k]
    return np.cumsum(v * dt)


def worst_10s(sec: np.ndarray, x: np.ndarray) -> float:
    """The largest change of x over any 10 s."""
    j = np.searchsorted(sec, sec + 10.0)
    ok = j < len(sec)
    return float(np.max(np.abs(x[j[ok]] - x[ok]))) if ok.any() else 0.0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="corridor", choices=sorted(lio_bench.SCENARIOS))
    ap.add_argument("--seeds", default="0,1", help="comma list of sim seeds")
    ap.add_argument("--duration", type=float, default=60.0, help="seconds of the scenario")
    ap.add_argument("--bin", type=float, default=3.0, help="seconds per time bin")
    ap.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "umi3d_bench_cache")
    args = ap.parse_args(argv)
    for seed in (int(s) for s in args.seeds.split(",")):
        for row in budget(args.scenario, seed, args.duration, args.cache, args.bin):
            print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
