"""A whole session → one dataset: episodes in parallel, resumable, past failures, with a summary.

    1. episodes   every `*.mcap` of the session becomes a fragment in the work folder (`episode.py`),
                  `jobs` at a time; the manifest lists each finished one with its input's size and mtime
    2. calibrate  the gripper range from the gripper-calibration episodes' measured widths
    3. assemble   kept frame runs of the task episodes, in file order, into the replay buffer

The work folder (default `DATASET.zarr.zip.work/`) holds fragments, LIO outputs and `manifest.json`. A
rerun skips finished episodes whose input and settings are unchanged; fragments are renamed into place
only when complete and the manifest is rewritten atomically by this process alone, so an interrupted
run followed by a rerun gives the same bytes as one uninterrupted run. Inputs are only ever read.
"""

from __future__ import annotations

import json
import sys
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass, field
from pathlib import Path

import numcodecs
import numpy as np

from schemas import RigCalibration
from umi3d.dataset.config import PackageConfig
from umi3d.dataset.episode import EpisodeError, fragment_frames, load_fragment, process_episode
from umi3d.dataset.gripper import CalibrationError, GripperRange, calibrate_range
from umi3d.dataset.layout import episode_arrays
from umi3d.dataset.progress import Progress
from umi3d.dataset.replay_buffer import ReplayBufferWriter
from umi3d.runtime.workers import episode_pool

MANIFEST = "manifest.json"


@dataclass
class Manifest:
    """Finished episodes of a work folder, valid for one settings digest."""

    path: Path
    digest: str
    finished: dict[str, dict] = field(default_factory=dict)

    @classmethod
    def load(cls, path: Path, digest: str) -> Manifest:
        if path.exists():
            data = json.loads(path.read_text())
            if data.get("digest") == digest:
                return cls(path, digest, data.get("finished", {}))
        return cls(path, digest)

    def is_done(self, mcap: Path) -> bool:
        entry = self.finished.get(mcap.name)
        fragment = self.path.parent / "episodes" / mcap.stem / "report.json"
        return entry is not None and entry["input"] == input_fingerprint(mcap) and fragment.exists()

    def mark_done(self, mcap: Path) -> None:
        self.finished[mcap.name] = {"input": input_fingerprint(mcap)}
        tmp = self.path.with_name(self.path.name + ".tmp")
        tmp.write_text(json.dumps({"digest": self.digest, "finished": self.finished}, indent=2) + "\n")
        tmp.replace(self.path)


def input_fingerprint(mcap: Path) -> dict:
    st = mcap.stat()
    return {"size": st.st_size, "mtime_ns": st.st_mtime_ns}


def _work(args: tuple) -> tuple[str, dict | None, str | None]:
    mcap, fragment, config, rig, reuse, threads = args
    try:
        return mcap.name, process_episode(mcap, fragment, config, rig, reuse, threads), None
    except (EpisodeError, CalibrationError) as e:
        return mcap.name, None, str(e) if str(e).startswith(mcap.name) else f"{mcap.name}: {e}"
    except Exception as e:  # one broken episode must not stop the others: say exactly what broke
        return mcap.name, None, f"{mcap.name}: {e!r}\n{traceback.format_exc()}"


@dataclass
class SessionResult:
    output: Path | None
    summary: dict


def package_session(
    session: Path,
    output: Path,
    config: PackageConfig | None = None,
    jobs: int = 1,
    work: Path | None = None,
    rig: RigCalibration | None = None,
    lio_reuse_dirs: tuple[Path, ...] = (),
    progress: bool = True,
    stop_after: int | None = None,
    threads: int = 2,
) -> SessionResult:
    """Package every episode of `session` into `output`, `jobs` episodes at a time, each on `threads`
    frame threads; `stop_after` ends stage 1 after that many newly finished episodes (to test resuming,
    as an interruption would). Neither number changes a byte of the output."""
    config = config or PackageConfig()
    session, output = Path(session), Path(output)
    work = Path(work) if work else output.with_name(output.name + ".work")
    if work.resolve().is_relative_to(session.resolve()) or output.resolve().is_relative_to(session.resolve()):
        raise ValueError(f"outputs must not go inside the session folder {session} (inputs are read-only)")
    episodes = sorted(session.glob("*.mcap"))
    if not episodes:
        raise ValueError(f"{session}: no .mcap episodes")
    (work / "episodes").mkdir(parents=True, exist_ok=True)
    manifest = Manifest.load(work / MANIFEST, config.digest())
    wall0, cpu0 = time.perf_counter(), time.process_time()

    # -- 1. episodes ------------------------------------------------------------------------------------
    todo = [p for p in episodes if not manifest.is_done(p)]
    failures: dict[str, str] = {}
    bar = Progress("episodes", len(episodes), enabled=progress, done=len(episodes) - len(todo))
    args = [(p, work / "episodes" / p.stem, config, rig, tuple(lio_reuse_dirs), threads) for p in todo]
    finished_now = 0

    def record(name: str, report: dict | None, error: str | None) -> None:
        nonlocal finished_now
        if error:
            failures[name] = error
        else:
            manifest.mark_done(session / name)
            finished_now += 1
        bar.step(name + (" FAILED" if error else ""))

    if jobs > 1 and len(args) > 1:
        with episode_pool(jobs) as pool:
            # Longest first, so a long episode does not start last and leave the other cores idle.
            largest_first = sorted(args, key=lambda a: -a[0].stat().st_size)
            names = {pool.submit(_work, a): a[0].name for a in largest_first}
            pending = set(names)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in sorted(done, key=lambda f: names[f]):
                    try:
                        record(*fut.result())
                    except Exception as e:  # the worker process itself died (killed, out of memory)
                        record(names[fut], None, f"{names[fut]}: worker died: {e!r}")
                if stop_after is not None and finished_now >= stop_after:
                    for fut in pending:
                        fut.cancel()
                    break
    else:
        for a in args:
            record(*_work(a))
            if stop_after is not None and finished_now >= stop_after:
                break
    bar.close()
    if stop_after is not None and any(not manifest.is_done(p) for p in episodes if p.name not in failures):
        return SessionResult(None, {"interrupted": True, "finished": sorted(manifest.finished)})

    # -- 2. calibrate -----------------------------------------------------------------------------------
    reports, arrays = {}, {}
    for p in episodes:
        if manifest.is_done(p):
            reports[p.name], arrays[p.name] = load_fragment(work / "episodes" / p.stem)
    calib_names = [n for n, r in reports.items() if r["kind"] == "gripper_calibration"]
    gripper, gripper_note = _gripper_range(calib_names, arrays, reports, config, rig, session)

    # -- 3. assemble ------------------------------------------------------------------------------------
    task = [n for n in sorted(reports) if reports[n]["kind"] == "task"]
    kept_runs = [(n, s) for n in task for s in reports[n]["decision"]["segments"]]
    out_path = None
    bar = Progress("assemble", len(kept_runs), enabled=progress)
    if kept_runs and gripper is not None:
        # Extra root attributes (UMI's loader reads only data/ and meta/); training takes the frame
        # rate from image_rate_hz, which gives the policy's step times.
        attrs = {"umi3d": {"session": session.name, "config": config.model_dump(mode="json"),
                           "episodes": [{"file": n, "frames": list(s)} for n, s in kept_runs],
                           "gripper_range_m": [gripper.min_width_m, gripper.max_width_m],
                           "image_rate_hz": _image_rate_hz(arrays)}}  # fmt: skip
        output.parent.mkdir(parents=True, exist_ok=True)
        codecs = {"camera0_range_mm": numcodecs.Blosc("zstd", 5, numcodecs.Blosc.BITSHUFFLE)}
        with ReplayBufferWriter(
            output, config.image.compression_level, attrs, codecs, config.image.out_hw
        ) as rb:
            for name, (start, end) in kept_runs:
                a = arrays[name]
                width = gripper.calibrate(a["filled_width_m"][start:end])
                data = episode_arrays(a["T_world_tcp"][start:end], width)
                if "range" in config.extras:
                    data["camera0_range_mm"] = a["range_mm"][start:end]
                frames = fragment_frames(work / "episodes" / Path(name).stem, a["rgb_offsets"], start, end)
                rb.add_episode(data, {"camera0_rgb": frames})
                bar.step(f"{name} [{start}, {end})")
        out_path = output
    bar.close()
    summary = _summary(session, output, reports, arrays, failures, gripper, gripper_note, out_path, config)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    summary["timing"] = {
        "wall_s": round(wall, 3),
        "jobs": jobs,
        "episodes_processed_now": len(todo) - len(failures),
        "demo_s_per_wall_s": round(summary["totals"]["demo_s"] / wall, 3) if wall > 0 else None,
        "parent_cpu_s": round(cpu, 3),
    }
    return SessionResult(out_path, summary)


def _gripper_range(calib_names, arrays, reports, config, rig, session) -> tuple[GripperRange | None, str]:
    if calib_names:
        measured = np.concatenate([arrays[n]["measured_width_m"] for n in calib_names])
        try:
            r = calibrate_range(measured, config.markers.min_calibration_rate)
            return r, f"from {len(calib_names)} gripper-calibration episode(s)"
        except CalibrationError as e:
            return None, f"gripper calibration failed: {e}"
    # No calibration episode: the rig file's range, if the session's episodes carry one.
    rig = rig or _first_rig(session, reports)
    if rig is None:
        return None, "no gripper-calibration episode and no rig calibration"
    g = rig.gripper
    return GripperRange(
        g.min_width_m, g.max_width_m, float("nan"), 0
    ), "no gripper-calibration episode: rig file"


def _first_rig(session: Path, reports: dict) -> RigCalibration | None:
    from services.recorder.reader import EpisodeReader

    for name in sorted(reports):
        with EpisodeReader(session / name) as ep:
            if (r := ep.rig()) is not None:
                return r
    return None


def _image_rate_hz(arrays: dict) -> float | None:
    """The median frame rate of the episodes' images, Hz."""
    fps = [
        (len(a["stamps_ns"]) - 1) / ((a["stamps_ns"][-1] - a["stamps_ns"][0]) / 1e9)
        for a in arrays.values()
        if len(a["stamps_ns"]) > 1
    ]
    return round(float(np.median(fps)), 3) if fps else None


def _summary(session, output, reports, arrays, failures, gripper, gripper_note, out_path, config) -> dict:
    rows = []
    for name in sorted(set(reports) | set(failures)):
        if name in failures:
            rows.append(
                {"episode": name, "kind": "?", "status": "failed", "why": failures[name].splitlines()[0]}
            )
            continue
        r = reports[name]
        row = {
            "episode": name,
            "kind": r["kind"],
            "frames": r["frames"],
            "duration_s": round(r["duration_s"], 3),
        }
        marker = np.isfinite(arrays[name]["measured_width_m"])
        row["marker_rate"] = round(float(marker.mean()), 4) if len(marker) else 0.0
        if r["kind"] == "task":
            d = r["decision"]
            row |= {
                "status": "kept" if d["kept"] else "dropped",
                "kept_frames": d["kept_frames"],
                "segments": d["segments"],
                "pose_ok_rate": round(d["pose_ok_frames"] / max(d["frames"], 1), 4),
                "long_gap_frames": d["long_gap_frames"],
                "lio_flags": r.get("lio_flags", {}),
                "lio_longest_unobserved_walk_s": r.get("lio_longest_unobserved_walk_s"),
                "why": "; ".join(d["reasons"]) or "all frames usable",
            }
        else:
            row |= {"status": "calibration", "why": gripper_note}
        rows.append(row)
    task = [r for r in rows if r.get("kind") == "task"]
    totals = {
        "episodes": len(rows),
        "task_episodes": len(task),
        "kept": sum(r["status"] == "kept" for r in task),
        "dropped": sum(r["status"] == "dropped" for r in task),
        "failed": len(failures),
        "dataset_episodes": sum(len(r["segments"]) for r in task),
        "dataset_frames": sum(r["kept_frames"] for r in task),
        "demo_s": round(sum(r["duration_s"] for r in rows if "duration_s" in r), 3),
        "image_rate_hz": _image_rate_hz(arrays),
    }
    return {
        "session": str(session),
        "output": str(out_path) if out_path else None,
        "gripper_range_m": None if gripper is None else [gripper.min_width_m, gripper.max_width_m],
        "gripper_note": gripper_note,
        "rules": config.rules.model_dump(mode="json"),
        "totals": totals,
        "episodes": rows,
    }


def print_table(summary: dict, file=None) -> None:
    """The per-episode table, then the totals, as plain text."""
    file = file or sys.stdout
    cols = (
        f"{'episode':<20} {'kind':<12} {'status':<11} {'frames':>6} {'kept':>6} {'pose ok':>7} {'marker':>6}"
    )
    print(cols + "  why", file=file)
    for r in summary["episodes"]:
        pose = f"{r['pose_ok_rate']:.0%}" if "pose_ok_rate" in r else ""
        marker = f"{r['marker_rate']:.0%}" if "marker_rate" in r else ""
        kind = r["kind"].replace("gripper_calibration", "calibration")
        print(
            f"{r['episode']:<20} {kind:<12} {r['status']:<11} {r.get('frames', ''):>6} "
            f"{r.get('kept_frames', ''):>6} {pose:>7} {marker:>6}  {r['why']}",
            file=file,
        )
    t, timing = summary["totals"], summary.get("timing", {})
    print(
        f"\n{t['kept']} kept, {t['dropped']} dropped, {t['failed']} failed of {t['task_episodes']} task "
        f"episodes; {t['dataset_episodes']} dataset episodes, {t['dataset_frames']} frames, "
        f"{t['demo_s']:.1f} s of demos"
        + (f"; {timing['wall_s']:.1f} s wall, {timing['demo_s_per_wall_s']} demo-s/s" if timing else ""),
        file=file,
    )
    print(f"gripper range {summary['gripper_range_m']} ({summary['gripper_note']})", file=file)
    if summary["output"]:
        print(f"dataset: {summary['output']}", file=file)
