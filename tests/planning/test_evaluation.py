"""The closed-loop evaluation: episodes per method, case, style and seed, and the rows it summarises."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import pytest

from hairbot.errors import ConfigError
from hairbot.planning.evaluation import PlanningEvalConfig, evaluate_planning, quick_config, summarise


def test_summarise_counts_rates_and_leaves_episodes_that_did_not_start_out():
    records = [
        {
            "method": "mppi",
            "case": "easy",
            "success": True,
            "final_relative_error": 0.5,
            "best_relative_error": 0.5,
            "steps": 2,
            "wall_s": 1.0,
        },
        {
            "method": "mppi",
            "case": "easy",
            "success": False,
            "final_relative_error": 0.95,
            "best_relative_error": 0.9,
            "steps": 4,
            "wall_s": 3.0,
        },
        {"method": "mppi", "case": "easy", "error": "left at its goal", "wall_s": 2.0},
    ]
    (row, empty) = summarise(records, ["mppi", "rule_based"], ["easy"])
    assert row["episodes"] == 2 and row["not_started"] == 1 and row["success_rate"] == 0.5
    assert row["final_relative_error"] == pytest.approx(0.725) and row["best_relative_error"] == pytest.approx(0.7)
    assert row["steps"] == 3 and row["wall_s"] == 2.0
    assert empty["episodes"] == 0 and math.isnan(empty["success_rate"])


def test_quick_protocol_runs_both_planners_and_the_json_is_strict(tmp_path):
    config = replace(quick_config(dynamics="identity", max_steps=1), styles=("pixie",))
    assert [e.method for e in config.episodes()] == ["mppi", "rule_based"]
    report = evaluate_planning(config)
    assert [(r["method"], r["case"]) for r in report["rows"]] == [("mppi", "easy"), ("rule_based", "easy")]
    for record in report["episodes"]:
        assert "error" in record or (record["relative_error"][0] == 1.0 and record["steps"] <= 1)
    json.dumps(report, allow_nan=True)


def test_bad_settings_are_one_line_errors():
    for change, pattern in (
        ({"methods": ("mpc",)}, r"^PlanningEvalConfig\.methods: expected"),
        ({"cases": ("messy",)}, r"^PlanningEvalConfig\.cases: expected"),
        ({"styles": ("mohawk",)}, "mohawk"),
    ):
        with pytest.raises(ConfigError, match=pattern):
            replace(PlanningEvalConfig(), **change).validate()
