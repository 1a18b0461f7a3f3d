"""The simulator's tools (bench_sim, contact_spread, contact_workload) at tiny sizes, against brute force."""

from __future__ import annotations

import numpy as np
import pytest

from hairbot.sim import HairSolver, checks
from tests.sim.helpers import (
    comb_sweep,
    scheduled,
    spiky_hair,
)


def test_bench_sim_runs_at_tiny_size_with_a_per_kernel_breakdown(tmp_path):
    import json
    import subprocess
    import sys

    from hairbot.assets import REPO_ROOT

    out = tmp_path / "bench.json"
    run = subprocess.run(
        [
            sys.executable,
            str(REPO_ROOT / "tools" / "bench_sim.py"),
            "--strands",
            "60",
            "--vertices",
            "16",
            "--steps",
            "2",
            "--from-step",
            "120",
            "--json",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    row = json.loads(out.read_text())["rows"][0]
    assert row["steps_per_s"] > 0 and 0 < row["comb_in_hair_from_step"] < 120 and row["timed_from_step"] == 121
    assert 0.0 < row["moving_fraction"] <= 1.0
    assert 0.0 < row["query_fraction"] <= 1.0 and 0.0 <= row["gravity_fraction"] <= 1.0
    kernels = row["kernel_ms_per_step"]
    assert {"solve_strands", "integrate"} <= set(kernels) and all(ms >= 0.0 for ms in kernels.values())


def test_contact_spread_counts_moved_and_far_strands_like_brute_force():
    import sys

    from hairbot.assets import REPO_ROOT
    from hairbot.demos.sim_stroke import demo_hair, demo_stroke
    from hairbot.sim.rollout import tool_pose_at

    sys.path.insert(0, str(REPO_ROOT / "tools"))
    from contact_spread import spread

    demo = demo_hair("cpu-small", strands=80, vertices=16)
    hair = demo.positions
    solver = HairSolver(hair, scheduled(), twist_gap=demo.twist_gap, device="cpu")
    stroke = demo_stroke(solver.head)
    steps = int(stroke.duration_s / solver.config.dt) + 20  # on past the stroke's end: the comb leaves
    rows = spread(solver, stroke, steps=steps, every=steps // 2)
    assert [r["step"] for r in rows] == [steps // 2, steps // 2 * 2]
    last = rows[-1]
    # Brute force: every rest vertex against the comb's centre line segment at each step's pose so far.
    points = hair.reshape(-1, 3).astype(np.float64)
    to_line = np.full(len(points), np.inf)
    for k in range(steps + 1):
        tip, axis, active = tool_pose_at(stroke, k * solver.config.dt)
        if not active:
            break
        t = np.clip((points - tip) @ axis, 0.0, solver.config.tool_length)
        to_line = np.minimum(to_line, np.linalg.norm(points - tip - t[:, None] * axis, axis=1))
    to_path = to_line.reshape(hair.shape[:2]).min(axis=1)
    moved = checks.strand_displacement(solver.positions()[0], hair) > 0.002
    assert last["moved"] == moved.sum() > 0
    assert last["moved_far"] == (moved & (to_path > 0.05)).sum()
    assert last["near"] == (to_path < 0.01).sum() > 0
    assert last["gravity_strands"] == solver.gravity_flags()[0].sum()
    assert last["fastest_m_s"] == pytest.approx(np.linalg.norm(solver.get_state().velocities, axis=-1).max())
    largest = checks.strand_displacement(solver.positions()[0], hair).max()
    assert last["largest_displacement_m"] == pytest.approx(largest)


@pytest.mark.parametrize("radius, vertices", [(None, 12), (0.005, 40)])  # every vertex / every 4th in contact
def test_contact_workload_counts_match_brute_force_pairs(radius, vertices):
    import sys

    from hairbot.assets import REPO_ROOT
    from hairbot.sim import contacts

    sys.path.insert(0, str(REPO_ROOT / "tools"))
    from contact_workload import workload

    hair = spiky_hair(strands=80, vertices=vertices, length=0.08)
    solver = HairSolver(hair, scheduled(**({} if radius is None else {"particle_radius": radius})), device="cpu")
    strides = solver.contact_grid.strides.numpy()
    assert set(strides) == ({1} if radius is None else {4})
    comb_sweep(solver, hair, 12)  # the comb pushes strands into their neighbours
    stats = workload(solver)
    # Brute force over all pairs, from integrate()'s prediction.
    cfg, n = solver.config, solver.num_vertices
    h = cfg.substep_dt
    x = solver.x.numpy().astype(np.float64)
    free = (solver.inv_mass.numpy() > 0.0)[:, None]
    falling = np.repeat(solver.gravity_on.numpy(), n)[:, None]
    assert 0 < falling.sum() < len(x)
    pred = x + free * (solver.v.numpy() * cfg.damping + np.asarray(cfg.gravity) * h * falling) * h
    moving = np.linalg.norm(pred - x, axis=1) > 1e-6
    dist = np.linalg.norm(pred[:, None] - pred[None], axis=-1)
    start = np.linalg.norm(x[:, None] - x[None], axis=-1)
    strand = np.arange(len(x)) // n
    member = np.isin(np.arange(len(x)), contacts.strided_members(strides, n))
    moving &= member
    other = (strand[:, None] != strand[None]) & member[None]
    reach = 2.0 * cfg.particle_radius
    within = (dist < reach) & other
    touching = within & (dist < np.minimum(reach, start))
    assert stats["in_contact"] == member.sum()
    assert stats["moving"] == moving.sum() > 0
    assert stats["within_2r"]["mean"] == pytest.approx(within[moving].sum(axis=1).mean(), rel=1e-6)
    assert stats["contacts"]["mean"] == pytest.approx(touching[moving].sum(axis=1).mean(), rel=1e-6)
    assert stats["candidates"]["mean"] >= stats["within_2r"]["mean"]


def test_bench_peers_runs_at_tiny_size_and_skips_missing_peers(tmp_path):
    import json
    import subprocess
    import sys

    from hairbot.assets import REPO_ROOT

    out = tmp_path / "peers.json"
    run = subprocess.run(
        [sys.executable, str(REPO_ROOT / "tools" / "bench_peers.py"), "--strands", "2", "--presets", "physical"]
        + ["--json", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    report = json.loads(out.read_text())
    dynamic = [r for r in report["rows"] if "tip_error" in r]
    assert len(dynamic) == 2 and dynamic[0]["tip_error"] < 0.02 and dynamic[1]["tip_error"] < 0.05
    assert all(abs(r["sag_ratio"] - 1.0) < 0.02 for r in report["rows"] if "sag_ratio" in r)
    for peer in report["peers"]:
        assert peer["installed"] or f"{peer['peer']}: skipped" in run.stdout
