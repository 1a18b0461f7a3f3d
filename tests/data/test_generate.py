"""Dataset generation: recorded shapes, locality of the changes, filters, resume after a kill, split runs, CLI,
the start settled under gravity with the physical preset."""

from __future__ import annotations

import filecmp
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from hairbot.cli import main as cli
from hairbot.data import (
    FILTERS,
    Shard,
    dataset_info,
    generate_dataset,
    generate_unit,
    preset_config,
    read_manifest,
    work_units,
)
from hairbot.data.store import REPORT, complete_shards
from hairbot.errors import ConfigError
from hairbot.sim import checks
from hairbot.state.motion import distance_to_tool_path
from hairbot.stroke import Stroke
from tests.data.helpers import STYLES, TINY

REPO = Path(__file__).resolve().parents[2]


def tiny(**changes):
    return preset_config("cpu-small", **{"styles": STYLES, "motions": 4, **TINY, **changes})


@pytest.fixture(scope="module")
def clean(tmp_path_factory) -> Path:
    """The reference dataset, made through the command line."""
    root = tmp_path_factory.mktemp("clean")
    config = root.parent / "tiny.json"
    config.write_text(json.dumps(TINY))
    code = cli(
        [
            "data",
            "generate",
            "--preset",
            "cpu-small",
            "--styles",
            ",".join(STYLES),
            "--motions",
            "4",
            "--out",
            str(root / "ds"),
            "--config",
            str(config),
            "--no-progress",
        ]
    )
    assert code == 0
    return root / "ds"


def same_shards(a: Path, b: Path, shards: int = 2) -> None:
    """Every file of every shard and the manifest byte-identical."""
    assert filecmp.cmp(a / "dataset.json", b / "dataset.json", shallow=False)
    sa, sb = complete_shards(a), complete_shards(b)
    assert sorted(sa) == sorted(sb) and len(sa) == shards
    for name in sa:
        files_a = sorted(p.relative_to(sa[name]) for p in sa[name].rglob("*") if p.is_file())
        files_b = sorted(p.relative_to(sb[name]) for p in sb[name].rglob("*") if p.is_file())
        assert files_a == files_b, name
        _, mismatch, errors = filecmp.cmpfiles(sa[name], sb[name], [str(f) for f in files_a], shallow=False)
        assert not mismatch and not errors, (name, mismatch, errors)


def test_transitions_have_the_recorded_shapes(clean):
    cfg = tiny()
    manifest = read_manifest(clean)
    assert manifest["units"] == [u.name for u in work_units(cfg)] == ["long_straight_middle-0000", "pixie-0000"]
    assert manifest["config"] == cfg.to_dict()
    for name, path in complete_shards(clean).items():
        shard = Shard(path)
        stats = shard.attrs["stats"]
        M, T, E = stats["states"], stats["candidates"], stats["strokes"]
        assert E == 4 and T == E * cfg.spans_per_stroke == 24
        assert M == 1 + E * cfg.segments  # the rest state + every stroke's boundaries (chained strokes share one)
        assert shard.read("states/occupancy").shape == (M, 64, 64, 128)
        assert shard.read("states/orientation").shape == (M, 64, 64, 128, 3)
        assert shard.read("states/displacement").shape == (M, 60, 16, 3)
        assert shard.read("transitions/key_tips").shape == (T, 16, 3)
        assert shard.read("tool/tip").shape[0] == 2
        assert len(shard.attrs["strokes"]) == E and shard.attrs["unit"]["split"] == (
            "train" if name.startswith("long") else "unseen"
        )
        reason = shard.read("transitions/reason")
        assert stats["transitions"] == int((reason == 0).sum()) > 0
        assert sum(stats["filtered"].values()) == T - stats["transitions"]
        # The states of a kept transition: recorded at its steps, in its world, valid.
        before, after = shard.read("transitions/before"), shard.read("transitions/after")
        step, world = shard.read("states/step"), shard.read("states/world")
        assert (step[before] == shard.read("transitions/step_start")).all()
        assert (step[after] == shard.read("transitions/step_stop")).all()
        assert (world[after] == shard.read("transitions/world")).all()
        assert shard.read("states/valid").all()
        occ = shard.read("states/occupancy")
        assert occ.reshape(M, -1).any(axis=1).all()
        ori = shard.read("states/orientation").astype(np.float32)
        norms = np.linalg.norm(ori[occ], axis=-1)
        assert np.abs(norms - 1).max() < 2e-3 and (ori[~occ] == 0).all()
        assert shard.attrs["code_version"]["hairbot"]


def test_states_change_near_the_motion_and_not_far_from_it(clean):
    near, far = [], []
    for path in complete_shards(clean).values():
        shard = Shard(path)
        rest = shard.read("hair/rest")
        keep = np.flatnonzero(shard.read("transitions/reason") == 0)
        before, after = shard.read("transitions/before"), shard.read("transitions/after")
        tips, axes = shard.read("transitions/key_tips"), shard.read("transitions/key_axes")
        duration = shard.read("transitions/duration_s")
        for t in keep:
            xb = rest + shard.read("states/displacement", int(before[t])).astype(np.float32)
            xa = rest + shard.read("states/displacement", int(after[t])).astype(np.float32)
            motion = Stroke(tips=tips[t].astype(float), axes=axes[t].astype(float), duration_s=float(duration[t]))
            distance = distance_to_tool_path(xb.reshape(-1, 3), motion).reshape(xb.shape[:2]).min(axis=1)  # [S]
            moved = np.linalg.norm(xa - xb, axis=-1).max(axis=1) > 0.002
            if (distance < 0.01).any():
                near.append(moved[distance < 0.01].mean())
            far.append(moved[distance > 0.05].mean())
    assert len(far) >= 5
    assert np.mean(near) > 0.5, near  # strands the comb passes through move
    assert np.mean(far) < 0.1, far  # strands 5 cm away mostly do not


def test_filters_remove_a_planted_diverged_and_a_planted_no_contact_stroke(tmp_path, monkeypatch):
    import hairbot.data.generate as gen
    import hairbot.data.simulate as simulate
    from hairbot.data.strokes import StrokeSampler
    from hairbot.sim.solver import HairSolver

    sample = StrokeSampler.sample
    calls = {"n": 0}

    def lifted(self, rng):  # the first stroke runs 20 cm above everything: it can touch no hair
        s = sample(self, rng)
        calls["n"] += 1
        if calls["n"] == 1:
            object.__setattr__(s, "tool_tips", s.tool_tips + np.array([0.0, 0.0, 0.2]))
        return s

    plan_unit, plans = simulate.plan_unit, []
    monkeypatch.setattr(
        simulate, "plan_unit", lambda strokes, config: plans.append(plan_unit(strokes, config)) or plans[-1]
    )
    step = HairSolver.step

    def poisoned(self):  # the world without the lifted stroke blows up at step 5
        if self.steps == 5:
            bad = 1 - int(plans[-1].stroke_world[0])
            x = self.x.numpy()
            x[(bad * self.num_strands + 7) * self.num_vertices + 3] = np.nan
            self.x.assign(x)
        step(self)

    monkeypatch.setattr(StrokeSampler, "sample", lifted)
    monkeypatch.setattr(HairSolver, "step", poisoned)
    cfg = tiny(styles=("long_straight_middle",))
    unit = work_units(cfg)[0]
    gen._write_or_check_manifest(tmp_path, cfg, [unit])
    result = generate_unit(cfg, unit, tmp_path)
    shard = Shard(complete_shards(tmp_path)[unit.name])
    reason = shard.read("transitions/reason")
    world, stroke = shard.read("transitions/world"), shard.read("transitions/stroke")
    names = np.array(("kept",) + FILTERS)[reason]
    good = shard.attrs["strokes"][0]["world"]
    bad = 1 - good
    assert (names[world == bad] == "diverged").all()
    assert set(names[stroke == 0]) == {"no_contact"}
    assert not shard.read("states/valid")[shard.read("states/world") == bad].any()
    assert (names[(world == good) & (stroke != 0)] != "diverged").all()  # untouched by the other world's NaNs
    assert result.stats["filtered"]["diverged"] == int((world == bad).sum())
    assert result.stats["filtered"]["no_contact"] >= cfg.spans_per_stroke


def test_pausing_the_worlds_that_finished_changes_no_byte_of_the_dataset(clean, tmp_path, monkeypatch):
    """A world pauses after its last recorded state; simulating it on (pausing disabled) gives the same shards,
    so the pause only saves the steps nobody records."""
    from hairbot.sim.solver import HairSolver

    asked = []
    monkeypatch.setattr(HairSolver, "set_paused", lambda self, paused: asked.append(np.array(paused)))
    config = tmp_path / "tiny.json"
    config.write_text(json.dumps(TINY))
    assert (
        cli(
            [
                "data",
                "generate",
                "--preset",
                "cpu-small",
                "--styles",
                ",".join(STYLES),
                "--motions",
                "4",
                "--out",
                str(tmp_path / "ds"),
                "--config",
                str(config),
                "--no-progress",
            ]
        )
        == 0
    )
    assert any(a.any() and not a.all() for a in asked), "one world should have finished before the other"
    same_shards(clean, tmp_path / "ds")


KILL = """
import os, signal, sys
import hairbot.data.simulate as simulate
flush = simulate._Voxelizer.flush
calls = []
def killing(self):
    calls.append(1)
    if len(calls) == 2:  # inside the second unit, after its shard was opened under the temporary name
        os.kill(os.getpid(), signal.SIGKILL)
    flush(self)
simulate._Voxelizer.flush = killing
from hairbot.cli import main
main(sys.argv[1:])
"""


def test_resume_after_a_kill_gives_the_uninterrupted_dataset_byte_for_byte(clean, tmp_path):
    root = tmp_path / "ds"
    config = tmp_path / "tiny.json"
    config.write_text(json.dumps(TINY))
    args = [
        "data",
        "generate",
        "--preset",
        "cpu-small",
        "--styles",
        ",".join(STYLES),
        "--motions",
        "4",
        "--out",
        str(root),
        "--config",
        str(config),
        "--no-progress",
    ]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(KILL), *args],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == -9, proc.stderr[-2000:]
    assert list(complete_shards(root)) == ["long_straight_middle-0000"]
    assert [p.name for p in (root / "shards").glob(".pixie-0000.tmp-*")], "the kill should leave a temporary"
    assert cli(args) == 0
    assert not list((root / "shards").glob(".*tmp*"))
    same_shards(clean, root)
    report = json.loads((root / REPORT).read_text())
    assert report["last_run"]["units_skipped"] == 1 and report["last_run"]["units_done"] == 1
    assert report["totals"] == dataset_info(clean)["totals"]


def test_pipelined_units_equal_the_sequential_run(clean, tmp_path):
    """Sampling the next unit, checking and voxelizing the recorded states and writing the last unit in threads
    (the GPU default) changes no byte."""
    summary = generate_dataset(tiny(), tmp_path, progress=False, pipelined=True)
    assert summary["units_done"] == 2 and set(summary["stage_s"]) == {
        "sample",
        "settle",
        "simulate",
        "record",
        "voxelize",
        "write",
    }
    same_shards(clean, tmp_path)


def test_an_error_in_the_record_thread_stops_the_run_and_leaves_no_shard(tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("check failed")

    monkeypatch.setattr(checks, "max_stretch", broken)
    with pytest.raises(RuntimeError, match="check failed"):
        generate_dataset(tiny(), tmp_path, progress=False, pipelined=True)
    assert complete_shards(tmp_path) == {} and not list((tmp_path / "shards").glob("*"))


def test_replaying_a_world_alone_reproduces_its_recorded_checks(clean, tmp_path):
    """tools/replay_world.py re-runs one world of a unit from the manifest: on the CPU its states' stretch and
    head penetration equal the shard's to the bit, and it saves the positions it is asked for."""
    unit, world = "pixie-0000", 1
    out, saved = tmp_path / "replay.json", tmp_path / "x.npz"
    run = subprocess.run(
        [
            sys.executable,
            str(REPO / "tools" / "replay_world.py"),
            str(clean),
            "--unit",
            unit,
            "--world",
            str(world),
            "--every",
            "0",
            "--save-at",
            "5",
            "--out",
            str(saved),
            "--json",
            str(out),
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    replayed = json.loads(out.read_text())["states"]
    shard = Shard(complete_shards(clean)[unit])
    mine = np.nonzero(shard.read("states/world") == world)[0]
    assert [s["state"] for s in replayed] == mine.tolist() and len(mine) >= 2
    np.testing.assert_array_equal(np.float32([s["stretch"] for s in replayed]), shard.read("states/stretch")[mine])
    np.testing.assert_array_equal(
        np.float32([s["penetration_m"] for s in replayed]), shard.read("states/penetration_m")[mine]
    )
    assert np.load(saved)["positions"].shape == shard.read("hair/rest").shape
    bad = subprocess.run(
        [sys.executable, str(REPO / "tools" / "replay_world.py"), str(clean), "--unit", "nope", "--world", "0"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2 and "pixie-0000" in bad.stderr  # names the units it has


def test_two_shards_of_a_split_run_equal_the_single_run(clean, tmp_path):
    cfg = tiny()
    first = generate_dataset(cfg, tmp_path, shard=(0, 2), progress=False)
    assert first["units_done"] == 1 and first["dataset"]["units"]["missing"] == ["pixie-0000"]
    second = generate_dataset(cfg, tmp_path, shard=(1, 2), progress=False)
    assert second["units_done"] == 1 and second["dataset"]["units"]["missing"] == []
    same_shards(clean, tmp_path)


def test_rerun_skips_complete_shards_and_a_changed_config_is_refused(clean):
    summary = generate_dataset(tiny(), clean, progress=False)
    assert summary["units_done"] == 0 and summary["units_skipped"] == 2
    with pytest.raises(ConfigError, match="motions"):
        generate_dataset(tiny(motions=5), clean, progress=False)


def test_shard_and_device_come_from_torchrun_variables():
    from hairbot.commands.data import resolve_device, resolve_shard

    assert resolve_shard(None, {}) == (0, 1)
    assert resolve_shard(None, {"RANK": "3", "WORLD_SIZE": "8"}) == (3, 8)
    assert resolve_shard("1/2", {"RANK": "3", "WORLD_SIZE": "8"}) == (1, 2)
    with pytest.raises(ConfigError, match="0 <= i < n"):
        resolve_shard("2/2")
    assert resolve_device("cuda", {"LOCAL_RANK": "5"}) == "cuda:5"
    assert resolve_device("cuda:1", {"LOCAL_RANK": "5"}) == "cuda:1"


def test_info_and_show_commands(clean, tmp_path, capsys):
    out = tmp_path / "info.json"
    assert cli(["data", "info", str(clean), "--json", str(out)]) == 0
    info = json.loads(out.read_text())
    assert set(info["splits"]) == {"train", "unseen"}
    assert info["styles"]["pixie"]["split"] == "unseen"
    assert info["totals"]["candidates"] == 48
    assert info["totals"]["transitions"] + sum(info["totals"]["filtered"].values()) == 48
    assert "long_straight_middle" in capsys.readouterr().out
    png = tmp_path / "t.png"
    assert cli(["data", "show", str(clean), "--index", "0", "--out", str(png), "--scale", "1"]) == 0
    assert png.stat().st_size > 1000
    assert cli(["data", "show", str(clean), "--index", "999", "--out", str(png)]) == 2


def test_config_errors_say_expected_and_got():
    with pytest.raises(ConfigError, match=r"GenerateConfig.max_span: expected in \[1, segments = 3\], got 4"):
        tiny(max_span=4)
    with pytest.raises(ConfigError, match="unknown hairstyle 'nope'"):
        tiny(styles=("nope",))
    with pytest.raises(ConfigError, match=r"unknown fields \['colour'\]"):
        tiny(sampler={"colour": 1})


@pytest.mark.parametrize("sag_m", [0.0, 0.03])
def test_nonlocal_change_counts_resting_strands_set_moving_far_away_not_settling_ones(sag_m):
    """Row 0 is the unit's start: the rest shape, or (sag_m > 0) the hair settled under gravity, every strand
    3 cm lower; "at rest" is measured from it."""
    from types import SimpleNamespace

    from hairbot.data.filters import moved_strands

    config = tiny()
    rest = np.zeros((4, 3, 3), np.float32)
    rest[:, :, 0] = np.linspace(0.0, 0.02, 3)  # four short strands along x, spaced 10 cm in y
    rest[:, :, 1] = np.arange(4)[:, None] * 0.1
    displacement = np.zeros((3, 4, 3, 3), np.float16)
    displacement[:, :, :, 2] = -sag_m  # the start (row 0) and where the strands stay unless moved
    displacement[1, 1] += 0.01  # strand 1 was moved by an earlier sub-motion (1 cm from the start)...
    displacement[2, 1] += 0.02  # ...and is still settling
    displacement[2, 2] += 0.005  # strand 2 was at rest and starts moving: a cascade if far from the comb
    displacement[2, 0] += 0.005  # strand 0 is moved by the comb, which passes right over it
    sim = SimpleNamespace(valid=np.array([True, True, True]), displacement=displacement)
    tips = np.tile([[0.01, 0.0, -sag_m]], (4, 1))  # the comb stays over strand 0, its axis along z
    axes = np.tile([[0.0, 0.0, 1.0]], (4, 1))
    moved, far = moved_strands(config, rest, sim, [1], [2], [tips], [axes], np.array([0.5]))
    assert moved.tolist() == [3]  # strands 0, 1, 2
    assert far.tolist() == [1]  # only strand 2: 20 cm from the comb and at rest before


def test_bench_datagen_counts_what_it_kept_and_keeps_the_dataset_if_asked(tmp_path):
    from hairbot.assets import REPO_ROOT

    out, figures = tmp_path / "data", tmp_path / "bench.json"
    command = [
        sys.executable,
        str(REPO_ROOT / "tools" / "bench_datagen.py"),
        "--strands",
        "60",
        "--vertices",
        "16",
        "--worlds",
        "2",
        "--motions",
        "2",
        "--kinematic-only",
        "--styles",
        "long_straight_middle,pixie",
        "--sim",
        '{"gravity_threshold": 0.007}',
        "--out",
        str(out),
        "--json",
        str(figures),
    ]
    run = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    bench = json.loads(figures.read_text())
    assert bench["styles"] == ["long_straight_middle", "pixie"]
    assert bench["candidates"] == bench["transitions"] + sum(bench["filtered"].values()) == 40
    assert bench["world_steps"] > 0 and bench["world_steps_per_s"] > 0
    assert bench["sim"]["gravity_threshold"] == 0.007 and bench["sim"]["particle_radius"] == 0.002  # merged
    assert read_manifest(out)["config"]["sim"]["gravity_threshold"] == 0.007  # and simulated with
    assert len(complete_shards(out)) == 2  # one unit per style, kept
    assert json.loads((out / REPORT).read_text())["totals"]["transitions"] == bench["transitions"]
    again = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert again.returncode == 2 and "exists" in again.stderr  # a resumed dataset would time nothing


def test_profile_rollout_times_every_step_of_the_unit_and_the_kernels_where_asked(tmp_path):
    from hairbot.assets import REPO_ROOT

    figures = tmp_path / "profile.json"
    run = subprocess.run(
        [
            sys.executable,
            str(REPO_ROOT / "tools" / "profile_rollout.py"),
            "--strands",
            "60",
            "--vertices",
            "16",
            "--worlds",
            "2",
            "--kinematic-only",
            "--at",
            "30",
            "--every",
            "20",
            "--json",
            str(figures),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    profile = json.loads(figures.read_text())
    spans = [tuple(r["steps"]) for r in profile["timeline"]]
    assert spans[0][0] == 2 and spans[-1][1] == profile["steps"]  # step 1 (compiling) untimed
    assert all(b[0] == a[1] + 1 for a, b in zip(spans, spans[1:]))  # every step once
    running = [r["worlds_running"] for r in profile["timeline"]]
    assert running[0] == 2 and running == sorted(running, reverse=True)  # finished worlds pause
    assert all(0.0 <= r["moving_fraction"] <= 1.0 and r["ms_per_step"] > 0 for r in profile["timeline"])
    assert {"solve_strands", "integrate"} <= set(profile["kernel_ms_per_step"]["30"])
    assert profile["world_steps_per_s"] > 0


# ---------------------------------------------------------------------------------- the settled start


def test_scheduled_gravity_starts_from_the_rest_shape_and_settles_nothing(clean, monkeypatch):
    """cpu-small and paper schedule gravity: no settle runs, the shards say settled_s 0 and their start state
    is the rest shape itself (the units are those of the code before the settle)."""
    import hairbot.data.simulate as simulate

    assert not tiny().settles and not preset_config("paper", styles=STYLES, motions=1).settles
    assert tiny(sim={"gravity_mode": "always"}).settles and preset_config("physical", styles=STYLES, motions=1).settles

    def refused(*args, **kwargs):
        raise AssertionError("settled hair with scheduled gravity")

    monkeypatch.setattr(simulate, "settle_hair", refused)
    assert simulate.settled_hair(tiny(), "pixie") is None
    for path in complete_shards(clean).values():
        shard = Shard(path)
        assert shard.attrs["settled_s"] == 0.0
        assert not shard.read("states/displacement", 0).any() and shard.read("states/stretch")[0] == 0.0


def test_an_older_manifest_resumes_where_the_settle_changes_nothing(clean, tmp_path):
    """A manifest from before `settle_s_gravity` existed: with scheduled gravity the dataset resumes; with
    gravity "always" its shards were not settled, so mixing in settled ones is refused."""
    import shutil

    from hairbot.data.store import MANIFEST, write_json

    old = tmp_path / "old"
    shutil.copytree(clean, old)
    manifest = read_manifest(old)
    del manifest["config"]["settle_s_gravity"]
    write_json(old / MANIFEST, manifest)
    assert generate_dataset(tiny(), old, progress=False)["units_skipped"] == 2
    physical = tiny(sim={"gravity_mode": "always"})
    manifest["config"]["sim"]["gravity_mode"] = "always"
    write_json(old / MANIFEST, manifest)
    with pytest.raises(ConfigError, match="settle_s_gravity"):
        generate_dataset(physical, old, progress=False)


PHYSICAL = {  # pixie 30 x 8 with the physical preset's own solver: 2 units of 1 stroke, settled for at most 1 s
    **TINY,
    "strands": 30,
    "vertices": 8,
    "worlds": 1,
    "strokes_per_world": 1,
    "sim": {},
    "settle_s_gravity": 1.0,
}


def physical(**changes):
    return preset_config("physical", **{"styles": ("pixie",), "motions": 2, **PHYSICAL, **changes})


@pytest.fixture(scope="module")
def settled_runs(tmp_path_factory):
    """The physical dataset generated in one run, the same by two workers that each settle afresh (as a new
    process would), and its first unit from the unsettled procedural shape."""
    import hairbot.data.simulate as simulate

    root = tmp_path_factory.mktemp("physical")
    simulate._settled.cache_clear()
    generate_dataset(physical(), root / "one", progress=False)
    for worker in (1, 0):
        simulate._settled.cache_clear()
        generate_dataset(physical(), root / "split", shard=(worker, 2), progress=False)
    generate_dataset(physical(motions=1, settle_s_gravity=0.0), root / "unsettled", progress=False)
    return root


def first_submotion_far_moved(root: Path) -> tuple[int, int]:
    """(strands, far_moved_strands) of the first shard's first stroke's first sub-motion."""
    shard = Shard(complete_shards(root)["pixie-0000"])
    first = np.flatnonzero(
        (shard.read("transitions/stroke") == 0)
        & (shard.read("transitions/first_segment") == 0)
        & (shard.read("transitions/last_segment") == 0)
    )
    assert len(first) == 1
    return shard.read("hair/rest").shape[0], int(shard.read("transitions/far_moved_strands")[first[0]])


def test_settled_hair_barely_moves_away_from_the_first_stroke(settled_runs):
    """From the procedural shape most strands sag during the first sub-motion, far from the comb (the
    `nonlocal_change` filter removes it); from the settled hair few do."""
    strands, unsettled = first_submotion_far_moved(settled_runs / "unsettled")
    _, settled = first_submotion_far_moved(settled_runs / "one")
    assert unsettled > physical().filters.max_far_moved_fraction * strands, unsettled
    assert settled <= 0.05 * strands, settled


def test_the_settled_start_is_recorded_and_the_rest_shape_kept(settled_runs):
    shard = Shard(complete_shards(settled_runs / "one")["pixie-0000"])
    hair = shard.read("hair/rest")
    assert 0.0 < shard.attrs["settled_s"] <= 1.0 + 1e-9
    np.testing.assert_array_equal(hair, simulate_hairstyle("pixie", physical()))  # the solver's rest shape
    start = hair + shard.read("states/displacement", 0).astype(np.float32)
    sag = np.linalg.norm(start - hair, axis=-1).max(axis=1)  # [S] m
    assert (sag > 0.002).mean() > 0.5  # most strands hang lower than their procedural shape
    assert read_manifest(settled_runs / "one")["config"]["settle_s_gravity"] == 1.0


def test_split_runs_that_settle_afresh_give_the_single_run_byte_for_byte(settled_runs):
    """Each worker (or a resumed run) settles its styles again: the same bits on the CPU."""
    same_shards(settled_runs / "one", settled_runs / "split")


def simulate_hairstyle(style: str, config) -> np.ndarray:
    from hairbot.hair.styles import make_hairstyle

    hair = make_hairstyle(style, num_strands=config.strands, num_vertices=config.vertices, seed=config.seed)
    return hair.positions.astype(np.float32)
