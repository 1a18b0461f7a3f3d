"""Table I's evaluation: the identity floor against an oracle, the figures and their bootstrap intervals, the
grid check and the command's report."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

import hairbot.data.dataset
from hairbot.dynamics.evaluation import FIGURES, EvalConfig, bootstrap_interval, evaluate, format_table
from hairbot.dynamics.protocol import DynamicsModel, IdentityDynamics
from hairbot.errors import ConfigError
from hairbot.state import HairState
from hairbot.state.grid import GridConfig
from tests.dynamics._tiny import TINY, one_torch_thread, tiny_states  # noqa: F401 (fixture)

GRID = TINY.grid


class Transitions(torch.utils.data.Dataset):
    """TransitionDataset's items on the tiny grid: the next state is the state shifted one voxel in +z; key poses
    through the grid's middle."""

    def __init__(self, size: int = 6):
        before = tiny_states(size, 3)
        self.before = before
        self.after = HairState(
            occupancy=torch.roll(before.occupancy, 1, dims=-1),
            orientation=torch.roll(before.orientation, 1, dims=-2),
            grid=GRID,
        )
        middle = np.asarray(GRID.origin_m) + 0.5 * np.asarray(GRID.shape) * GRID.voxel_m
        self.tips = torch.tensor(np.linspace(middle - [0.1, 0, 0], middle + [0.1, 0, 0], 4), dtype=torch.float32)
        self.shards = type("Shards", (), {"grid": GRID})()

    def __len__(self):
        return len(self.before.occupancy)

    def __getitem__(self, i):
        return {
            "occupancy": self.before.occupancy[i],
            "orientation": self.before.orientation[i],
            "next_occupancy": self.after.occupancy[i],
            "next_orientation": self.after.orientation[i],
            "key_tips": self.tips,
            "key_axes": torch.tensor([[0.0, 0.0, 1.0]] * 4),
            "duration_s": torch.tensor(1.0),
        }


class Oracle(DynamicsModel):
    """Predicts the true next state (the shift)."""

    name = "oracle"
    grid = GRID

    def _predict(self, states, motions, strands):
        s = states.to_torch()
        return HairState(
            occupancy=torch.roll(s.occupancy, 1, dims=-1), orientation=torch.roll(s.orientation, 1, dims=-2), grid=GRID
        )


@pytest.fixture()
def data(monkeypatch):
    monkeypatch.setattr(hairbot.data.dataset, "TransitionDataset", lambda root, split, motion_map: Transitions())


def test_the_oracle_scores_zero_and_the_identity_model_does_not(data):
    report = evaluate(
        {"identity": IdentityDynamics(grid=GRID), "oracle": Oracle()}, "unused", EvalConfig(points=300, bootstrap=200)
    )
    identity, oracle = report["rows"]
    assert report["transitions"] == 6 and identity["transitions"] == oracle["transitions"] == 6
    for figure in FIGURES:
        assert oracle[figure] == pytest.approx(0.0, abs=1e-9), figure
        assert identity[figure] > 0.0, figure
        low, high = identity[f"{figure}_ci"]
        assert low <= identity[figure] <= high
    assert identity["cd_point_mean"] == pytest.approx(GRID.voxel_m, rel=0.6)  # one voxel off
    assert "identity" in format_table(report) and "oracle" in format_table(report)


def test_limit_spreads_over_the_split_and_a_model_on_another_grid_is_refused(data):
    report = evaluate({"identity": IdentityDynamics(grid=GRID)}, "unused", EvalConfig(limit=3, points=200, bootstrap=0))
    assert (
        report["transitions"] == 3 and report["rows"][0]["cd_point_mean_ci"] == [pytest.approx(np.nan, nan_ok=True)] * 2
    )
    with pytest.raises(ConfigError, match="expects the grid"):
        evaluate({"identity": IdentityDynamics(grid=GridConfig())}, "unused", EvalConfig(points=200, bootstrap=0))


def test_bootstrap_interval_covers_the_mean_and_narrows_with_more_data():
    rng = np.random.default_rng(0)
    few, many = rng.normal(1.0, 1.0, 20), rng.normal(1.0, 1.0, 2000)
    lo_f, hi_f = bootstrap_interval(few, 500, 0.95, 0)
    lo_m, hi_m = bootstrap_interval(many, 500, 0.95, 0)
    assert lo_f < few.mean() < hi_f and lo_m < many.mean() < hi_m
    assert hi_m - lo_m < 0.3 * (hi_f - lo_f)


def test_the_command_writes_the_report_and_bad_input_is_one_line(data, tmp_path, monkeypatch, capsys):
    from hairbot.cli import main

    monkeypatch.setattr(
        "hairbot.commands.eval.load_models", lambda names, root, device: {"identity": IdentityDynamics(grid=GRID)}
    )
    (tmp_path / "ds").mkdir()
    out = tmp_path / "t1.json"
    code = main(
        [
            "eval",
            "dynamics",
            "--models",
            "identity",
            "--data",
            str(tmp_path / "ds"),
            "--json",
            str(out),
            "--points",
            "200",
            "--bootstrap",
            "50",
            "--no-progress",
        ]
    )
    assert code == 0
    report = json.loads(out.read_text())
    assert json.loads(capsys.readouterr().out) == report and report["models"] == ["identity"]
    assert main(["eval", "dynamics", "--models", "identity", "--data", str(tmp_path / "nope")]) == 2
    assert "--data" in capsys.readouterr().err


class Empty(DynamicsModel):
    """Predicts no hair at all (an undertrained model can)."""

    name = "empty"
    grid = GRID

    def _predict(self, states, motions, strands):
        s = states.to_torch()
        return HairState(
            occupancy=torch.zeros_like(s.occupancy), orientation=torch.zeros_like(s.orientation), grid=GRID
        )


def test_empty_predictions_have_no_figures_and_are_counted(data):
    report = evaluate({"empty": Empty(), "oracle": Oracle()}, "unused", EvalConfig(points=200, bootstrap=0))
    empty, oracle = report["rows"]
    assert empty["empty_predictions"] == 6 and oracle["empty_predictions"] == 0
    assert all(np.isnan(empty[f]) and empty[f"{f}_count"] == 0 for f in FIGURES)
    assert "empty (6 empty)" in format_table(report)
