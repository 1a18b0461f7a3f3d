"""Loaders: which kind a path is, the frames each kind makes, one-line errors for anything else."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hairbot.viewer.errors import ViewerError
from hairbot.viewer.layers import LayerBuilder, LayerToggles
from hairbot.viewer.source import open_source, source_kind
from tests.viewer.helpers import STRANDS, VERTICES, hair, stroke, write_episode, write_run_log, write_sim_run


def test_kinds(tmp_path: Path):
    assert source_kind(write_sim_run(tmp_path / "sim")) == "sim run"
    assert source_kind(write_episode(tmp_path / "episode")) == "episode"
    assert source_kind(write_run_log(tmp_path / "log" / "run.jsonl")) == "execution log"
    assert source_kind(tmp_path / "log") == "execution log"
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "dataset.json").write_text("{}")
    assert source_kind(tmp_path / "data") == "dataset"
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps({"t": [0.0, 0.1], "q": [[0.0] * 6] * 2, "passed": True}))
    assert source_kind(plan) == "arm plan"
    assert source_kind(Path("scenes/combing.xml")) == "scene"


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda p: p / "missing", "no such file or folder"),
        (lambda p: p, "not a path the viewer reads; expected a `hairbot sim` folder"),
        (lambda p: (p / "x.json").write_text("[1, 2]") and p / "x.json", "not a path the viewer reads"),
        (lambda p: (p / "x.json").write_text("{nope") and p / "x.json", "not valid JSON"),
    ],
)
def test_unknown_paths_raise_one_line_errors(tmp_path: Path, make, match):
    with pytest.raises(ViewerError, match=match) as info:
        open_source(make(tmp_path))
    assert "\n" not in str(info.value)


def test_sim_run_frames(tmp_path: Path):
    source = open_source(write_sim_run(tmp_path / "sim"))
    assert len(source) == 2 and source.kind == "sim run"
    first, last = source.frame(0), source.frame(1)
    assert first.strands.shape == (STRANDS, VERTICES, 3) and first.tool_t_s == 0.0
    assert last.tool_t_s == pytest.approx(stroke().duration_s) and last.beside_label == "initial"
    assert np.abs(last.strands - last.reference).max() > 0.005
    assert "strands: 60" in first.text
    layers = LayerBuilder().layers(1, last, LayerToggles(color_by="displacement"))
    assert len(layers["hair"]) == STRANDS * (VERTICES - 1) and len(layers["beside"]) == len(layers["hair"])
    assert len(layers["tool_path"]) == len(stroke().tips) - 1 and len(layers["tool"]) == 1
    assert layers["voxels"] is None and layers["motion"] is None  # off by default
    with pytest.raises(ViewerError, match="out of range"):
        source.frame(2)


def test_sim_run_with_mismatched_files(tmp_path: Path):
    from hairbot.hair.io import save_hair
    from hairbot.hair.strands import Strands

    folder = write_sim_run(tmp_path / "sim")
    save_hair(Strands(positions=hair()[:10]), folder / "final.npz")
    with pytest.raises(ViewerError, match="initial.npz is"):
        open_source(folder)


def test_episode_without_strands_shows_the_neat_hair_and_says_so(tmp_path: Path):
    source = open_source(write_episode(tmp_path / "episode", steps=2))
    assert len(source) == 4  # goal, initial, 2 steps
    labels = [source.frame(k).label for k in range(4)]
    assert labels[0].startswith("goal") and labels[1].startswith("initial") and labels[3].startswith("step 2")
    assert "0.600" in labels[3]
    assert "strands.npz is absent" in source.frame(2).text
    assert len(source.frame(1).other_strokes) == 1 and source.frame(2).stroke is not None
    what, values = source.curve
    assert what == "relative error" and np.isnan(values[0]) and values[1:].tolist() == [1.0, 0.8, 0.6]
    np.testing.assert_allclose(source.frame(0).strands, hair())


def test_episode_with_strands_shows_the_prediction_beside(tmp_path: Path):
    source = open_source(write_episode(tmp_path / "episode", with_strands=True, steps=2))
    step = source.frame(2)
    assert step.beside is not None and step.beside_label.startswith("predicted")
    assert not np.allclose(step.strands, step.reference)


def test_execution_log_frames_and_events(tmp_path: Path):
    source = open_source(write_run_log(tmp_path / "run.jsonl", samples=5))
    assert len(source) == 5 and source.arm_track.shape == (5, 6)
    assert source.frame(0).arm_q.shape == (6,) and "executed" in source.frame(0).label
    assert any("watchdog" in source.frame(k).text for k in range(5))
    assert any("stop" in source.frame(k).text for k in range(5))


def test_execution_log_without_samples_and_with_a_bad_line(tmp_path: Path):
    empty = tmp_path / "empty.jsonl"
    empty.write_text(json.dumps({"t": 0.0, "kind": "header", "format": "hairbot-runlog"}) + "\n")
    source = open_source(empty)
    assert len(source) == 1 and source.arm_track is None and "no arm samples" in source.frame(0).label
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"t": 0, "q": [0, 0, 0, 0, 0, 0]}\n{oops\n')
    with pytest.raises(ViewerError, match=r"bad.jsonl:2: not a JSON object"):
        open_source(bad)
    short = tmp_path / "short.jsonl"
    short.write_text('{"t": 0, "q": [0, 0, 0]}\n')
    with pytest.raises(ViewerError, match=r"q \[T\]\[6\]"):
        open_source(short)


def test_arm_plan_is_thinned_to_the_frame_limit(tmp_path: Path):
    from hairbot.viewer.arm_track import MAX_TRACK_FRAMES

    plan = tmp_path / "plan.json"
    t = np.linspace(0, 5, 1001)
    q = np.zeros((1001, 6))
    q[:, 0] = np.linspace(0, 0.5, 1001)
    stroke().save(tmp_path / "stroke.json")
    plan.write_text(json.dumps({"t": t.tolist(), "q": q.tolist(), "passed": True, "stroke": "stroke.json"}))
    source = open_source(plan)
    assert len(source) <= MAX_TRACK_FRAMES + 1 and source.arm_track.shape == (1001, 6)
    assert source.frame(0).stroke is not None  # found beside the plan
    np.testing.assert_allclose(source.frame(len(source) - 1).arm_q, q[-1])
    assert "checks passed" in source.title


class FakeTransitions:
    """Two transitions in TransitionDataset's item layout."""

    def __init__(self):
        from hairbot.state.grid import GridConfig

        self.shards = type("Shards", (), {"grid": GridConfig(shape=(8, 8, 8), voxel_m=0.04, origin_m=(-0.16,) * 3)})

    def __len__(self) -> int:
        return 2

    def __getitem__(self, i: int) -> dict:
        h = hair()
        occ = np.zeros((8, 8, 8), bool)
        occ[4, 4, 4 + i] = True
        ori = np.zeros((8, 8, 8, 3), np.float32)
        ori[..., 2] = 1.0
        st = stroke().resample(16)
        return {
            "strands": h,
            "next_strands": h + 0.001 * (i + 1),
            "occupancy": occ,
            "orientation": ori,
            "next_occupancy": occ,
            "next_orientation": ori,
            "key_tips": st.tips,
            "key_axes": st.axes,
            "duration_s": np.float32(0.5),
            "style": "pixie",
        }


def test_dataset_frames_pair_before_and_after(tmp_path: Path):
    from hairbot.viewer.dataset_source import DatasetSource

    source = DatasetSource(FakeTransitions(), tmp_path)
    assert len(source) == 4
    before, after = source.frame(2), source.frame(3)
    assert "transition 1 before" in before.label and "transition 1 after" in after.label
    assert before.beside is None and after.beside_label == "before"
    np.testing.assert_allclose(after.strands - after.reference, 0.002, atol=1e-6)
    assert after.state.occupancy.sum() == 1 and after.stroke.duration_s == pytest.approx(0.5)
    layers = LayerBuilder().layers(3, after, LayerToggles(voxels=True))
    assert len(layers["voxels"]) == 1


def test_dataset_folder_that_is_not_a_dataset(tmp_path: Path):
    (tmp_path / "dataset.json").write_text("{}")
    with pytest.raises(ViewerError, match=str(tmp_path)):
        open_source(tmp_path)


def test_save_episode_strands_round_trips_through_the_viewer(tmp_path: Path):
    from types import SimpleNamespace

    from hairbot.viewer.episode_source import save_episode_strands

    goal = hair()
    steps = [
        SimpleNamespace(strands=goal + 0.002 * (k + 1), plan=SimpleNamespace(predicted_strands=goal + 0.001))
        for k in range(2)
    ]
    result = SimpleNamespace(goal_strands=goal, initial_strands=goal + 0.01, steps=steps)
    folder = write_episode(tmp_path / "episode", steps=2)
    save_episode_strands(result, folder)
    source = open_source(folder)
    np.testing.assert_allclose(source.frame(1).strands, goal + 0.01, atol=1e-6)
    np.testing.assert_allclose(source.frame(3).strands, goal + 0.004, atol=1e-6)
    np.testing.assert_allclose(source.frame(3).beside, goal + 0.001, atol=1e-6)
    assert "absent" not in source.frame(3).text


def test_execute_sim_folder_and_a_folder_of_run_logs(tmp_path: Path):
    folder = write_sim_run(tmp_path / "execute")
    (folder / "initial.npz").rename(folder / "hair_before.npz")
    (folder / "final.npz").rename(folder / "hair_after.npz")
    (folder / "stroke.json").unlink()
    source = open_source(folder)
    assert source.kind == "sim run" and len(source) == 2 and source.frame(1).stroke is None
    runs = tmp_path / "hairbot-runs"
    write_run_log(runs / "run-20261221T100000Z.jsonl", samples=2)
    write_run_log(runs / "run-20261221T110000Z.jsonl", samples=4)
    source = open_source(runs)
    assert source.path.name == "run-20261221T110000Z.jsonl" and len(source) == 4
