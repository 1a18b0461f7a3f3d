"""Benchmark the robot pipeline per 16-pose stroke on CPU: IK (mink) + timing (Ruckig) + safety checks.

    python tools/bench_ik.py                       # 20 random scalp strokes, from home and chained
    python tools/bench_ik.py --strokes 5 --json out/bench_ik.json

Strokes: 16 poses over the scalp (great-circle paths between random points of the upper scalp on the arm's
side, tip 4 mm off the surface, tool axis = outward normal tilted up), 8 cm/s nominal. Three scenarios:
  home         full `plan_stroke` from the home pose (approach, descent, stroke, retreat; about 8 s of motion)
  chained      full `plan_stroke` from where the previous stroke ended (the closed-loop case)
  stroke_only  the stroke alone: IK of its sub-targets from its first pose, Ruckig timing, every safety rule
Reported per stage (median and 90th percentile over strokes of the fastest of --repeat runs, ms): IK, timing,
safety (+ planning checks), total; the target is a total under 20 ms per stroke. Strokes that are unreachable
or fail a check are counted, not timed.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from pathlib import Path

import numpy as np

from hairbot.errors import SafetyViolation, UnreachablePose
from hairbot.head import default_head
from hairbot.robot.ik import interpolate_poses
from hairbot.robot.model import default_robot
from hairbot.robot.plan import StrokePlanner
from hairbot.robot.safety import check_trajectory
from hairbot.robot.timing import time_path
from hairbot.stroke import TOOL_RADIUS_M, Stroke

CRANIUM_CENTER = np.array([0.0, -0.01, 0.025])


def scalp_stroke(rng: np.random.Generator, poses: int = 16, speed_m_s: float = 0.08) -> Stroke:
    """A random front-to-back-ish stroke over the upper scalp on the subject's right (the arm's side)."""
    head = default_head()

    def direction(polar_deg: float, side_deg: float) -> np.ndarray:
        a, s = math.radians(polar_deg), math.radians(side_deg)
        d = np.array([math.sin(s) * math.cos(a), -math.sin(a), math.cos(s) * math.cos(a)])
        return d / np.linalg.norm(d)

    d0 = direction(rng.uniform(-55, -25), rng.uniform(-45, 10))
    d1 = direction(rng.uniform(20, 50), rng.uniform(-45, 10))
    angle = math.acos(float(np.clip(d0 @ d1, -1, 1)))
    tips, axes = [], []
    for u in np.linspace(0.0, 1.0, poses):
        d = (math.sin((1 - u) * angle) * d0 + math.sin(u * angle) * d1) / math.sin(angle)
        r = np.linspace(0.04, 0.2, 2001)
        pts = CRANIUM_CENTER + r[:, None] * d
        p = pts[int(np.argmax(head.sdf(pts) >= TOOL_RADIUS_M))]
        n = head.sdf_gradient(p[None])[0]
        a = n + 0.5 * np.array([0.0, 0.0, 1.0])
        tips.append(p)
        axes.append(a / np.linalg.norm(a))
    return Stroke.from_tips(np.array(tips), np.array(axes), speed_m_s=speed_m_s)


def run(strokes: int, seed: int, repeat: int = 3) -> dict:
    rng = np.random.default_rng(seed)
    planner = StrokePlanner(default_robot())
    home = planner.robot.home_q
    batch = [scalp_stroke(rng) for _ in range(strokes)]
    planner.plan(batch[0], home, raise_on_violation=False)  # warm up (imports, caches)
    results = {}
    for scenario in ("home", "chained"):
        rows, failures = [], {"unreachable": 0, "check_failed": 0}
        q = home
        for stroke in batch:
            best = None
            try:
                for _ in range(repeat):  # the fastest of a few runs: the figure least disturbed by other load
                    t0 = time.perf_counter()
                    checked = planner.plan(stroke, q)
                    wall = time.perf_counter() - t0
                    if best is None or wall < best[0]:
                        best = (wall, checked)
            except UnreachablePose:
                failures["unreachable"] += 1
                continue
            except SafetyViolation:
                failures["check_failed"] += 1
                continue
            wall, checked = best
            rows.append(
                {
                    **{k: v * 1000 for k, v in checked.timings_s.items()},
                    "wall": wall * 1000,
                    "samples": len(checked.t),
                    "duration_s": checked.trajectory.duration_s,
                    "ik_iterations": checked.ik_iterations,
                }
            )
            if scenario == "chained":
                q = checked.q[-1]
        summary = {}
        for key in ("ik", "timing", "safety", "total", "wall", "samples", "duration_s", "ik_iterations"):
            values = np.array([r[key] for r in rows]) if rows else np.array([np.nan])
            summary[key] = {"median": float(np.median(values)), "p90": float(np.percentile(values, 90))}
        results[scenario] = {"planned": len(rows), "failures": failures, "stats": summary}
    results["stroke_only"] = stroke_only(planner, batch, repeat)
    return {
        "strokes": strokes,
        "poses_per_stroke": 16,
        "seed": seed,
        "repeat": repeat,
        "rate_hz": planner.config.timing.rate_hz,
        "cpu": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "target_ms": 20.0,
        "scenarios": results,
    }


def stroke_only(planner: StrokePlanner, batch: list[Stroke], repeat: int) -> dict:
    """The stroke itself, without approach/descent/retreat: IK of its sub-targets from a configuration already
    at its first pose, Ruckig timing of that path (rest to rest), and every safety rule on those samples."""
    cfg = planner.config
    rows, failures = [], {"unreachable": 0, "check_failed": 0}
    for stroke in batch:
        tips, axes, key, tau = interpolate_poses(
            stroke.tips, stroke.axes, cfg.ik.max_step_m, cfg.ik.max_step_rad, times=stroke.times, smooth=True
        )
        try:
            q0 = planner.ik.solve(planner.robot.home_q, tips[:1], axes[:1], np.array([0.1])).q[0]
        except UnreachablePose:
            failures["unreachable"] += 1
            continue
        best = None
        for _ in range(repeat):
            t0 = time.perf_counter()
            ik = planner.ik.solve(q0, tips, axes, np.r_[0.05, np.diff(tau)], key)
            t1 = time.perf_counter()
            q, qd, qdd, _ = time_path(
                ik.q, tau - tau[0], 1.0, cfg.timing.ramp_s, cfg.timing.stroke_limits(), cfg.timing.dt
            )
            t2 = time.perf_counter()
            report = check_trajectory(
                np.arange(len(q)) * cfg.timing.dt, q, qd, qdd, planner.robot, cfg.safety, planner.head
            )
            t3 = time.perf_counter()
            row = {
                "ik": (t1 - t0) * 1e3,
                "timing": (t2 - t1) * 1e3,
                "safety": (t3 - t2) * 1e3,
                "total": (t3 - t0) * 1e3,
                "wall": (t3 - t0) * 1e3,
                "samples": len(q),
                "duration_s": len(q) * cfg.timing.dt,
                "ik_iterations": ik.iterations,
                "passed": report.passed,
            }
            if best is None or row["total"] < best["total"]:
                best = row
        if not best["passed"]:
            failures["check_failed"] += 1
        rows.append(best)
    summary = {}
    for key in ("ik", "timing", "safety", "total", "wall", "samples", "duration_s", "ik_iterations"):
        values = np.array([r[key] for r in rows]) if rows else np.array([np.nan])
        summary[key] = {"median": float(np.median(values)), "p90": float(np.percentile(values, 90))}
    return {"planned": len(rows), "failures": failures, "stats": summary}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--strokes", type=int, default=20, help="random strokes per scenario")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=3, help="runs per stroke; the fastest is reported")
    parser.add_argument("--json", type=Path, default=None, help="write the figures here")
    args = parser.parse_args()
    report = run(args.strokes, args.seed, args.repeat)
    for scenario, res in report["scenarios"].items():
        st = res["stats"]
        print(
            f"{scenario:8s} planned {res['planned']}/{report['strokes']} (failures {res['failures']}); per stroke, "
            f"median / p90 ms: IK {st['ik']['median']:.1f} / {st['ik']['p90']:.1f}, timing {st['timing']['median']:.1f}"
            f" / {st['timing']['p90']:.1f}, safety {st['safety']['median']:.1f} / {st['safety']['p90']:.1f}, "
            f"total {st['total']['median']:.1f} / {st['total']['p90']:.1f} (target < {report['target_ms']:.0f}); "
            f"{st['samples']['median']:.0f} samples = {st['duration_s']['median']:.2f} s of motion, "
            f"{st['ik_iterations']['median']:.0f} IK iterations"
        )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1))
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
