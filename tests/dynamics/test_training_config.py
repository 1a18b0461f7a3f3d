"""TrainConfig: validation messages, the JSON round trip, unknown keys, presets and --config forms."""

from __future__ import annotations

import json

import pytest

from hairbot.dynamics.training.config import PRESETS, TrainConfig, load_config
from hairbot.dynamics.training.optim import WarmupCosine
from hairbot.errors import ConfigError


def test_json_round_trip_of_every_preset():
    for name, make in PRESETS.items():
        config = make().validate()
        again = TrainConfig.from_json(config.to_json())
        assert again == config, name
        assert isinstance(again.betas, tuple)


def test_unknown_keys_are_rejected_in_one_line_naming_the_valid_ones():
    with pytest.raises(ConfigError) as info:
        TrainConfig.from_dict({"steps": 3, "lrr": 0.1, "bogus": 1})
    text = str(info.value)
    assert "\n" not in text
    assert "unknown fields ['bogus', 'lrr']" in text and "'lr'" in text


@pytest.mark.parametrize(
    ("changes", "expected"),
    [
        ({"steps": 0}, "TrainConfig.steps: expected an integer >= 1, got 0"),
        ({"steps": 2.5}, "TrainConfig.steps: expected an integer >= 1, got 2.5"),
        (
            {"global_batch": 10, "micro_batch": 4},
            "TrainConfig.global_batch: expected a multiple of micro_batch 4, got 10",
        ),
        ({"lr": -1.0}, "TrainConfig.lr: expected a number > 0, got -1.0"),
        ({"min_lr": 1.0, "lr": 0.1}, "TrainConfig.min_lr: expected a number in [0, lr=0.1], got 1.0"),
        ({"betas": (0.9, 1.5)}, "TrainConfig.betas: expected two numbers in [0, 1), got (0.9, 1.5)"),
        (
            {"eval_interval": 7, "log_interval": 5},
            "TrainConfig.eval_interval: expected 0 or a multiple of log_interval",
        ),
        ({"device": "gpu"}, "TrainConfig.device: expected 'cpu', 'cuda' or 'cuda:N', got 'gpu'"),
        ({"bf16": "yes"}, "TrainConfig.bf16: expected true or false, got 'yes'"),
    ],
)
def test_validate_says_the_field_what_was_expected_and_what_came(changes, expected):
    with pytest.raises(ConfigError, match=None) as info:
        TrainConfig(**changes).validate()
    assert str(info.value).startswith(expected), str(info.value)


def test_accumulation_splits_the_global_batch_over_ranks():
    config = TrainConfig(global_batch=16, micro_batch=4)
    assert (config.accumulation(1), config.accumulation(2), config.accumulation(4)) == (4, 2, 1)
    with pytest.raises(ConfigError, match="micro_batch x ranks = 4 x 3 = 12, got 16"):
        config.accumulation(3)


def test_load_config_from_a_name_a_file_and_inline_json(tmp_path):
    assert load_config("toy") == PRESETS["toy"]()
    path = tmp_path / "c.json"
    path.write_text(json.dumps({"steps": 7, "lr": 0.5}))
    assert (load_config(str(path)).steps, load_config(str(path)).lr) == (7, 0.5)
    inline = load_config('{"preset": "toy", "steps": 3}')
    assert inline == PRESETS["toy"]().replace(steps=3)
    with pytest.raises(ConfigError, match="expected a preset name"):
        load_config("no_such_preset")
    with pytest.raises(ConfigError, match="unknown preset 'nope'"):
        load_config('{"preset": "nope"}')
    with pytest.raises(ConfigError, match="not valid JSON"):
        load_config("{steps: 3}")


def test_differences_leave_out_the_fields_a_resume_may_change():
    a = TrainConfig(steps=10, lr=0.1)
    b = TrainConfig(steps=20, lr=0.2, device="cuda", log_interval=5)
    assert a.differences(b) == {"lr": (0.1, 0.2)}


def test_schedule_warms_up_then_decays_to_the_floor():
    f = WarmupCosine(warmup_steps=4, decay_steps=20, min_ratio=0.1)
    values = [f(s) for s in range(25)]
    assert values[:4] == sorted(values[:4]) and values[3] < 1.0
    assert values[4] == pytest.approx(1.0)
    assert all(a >= b for a, b in zip(values[4:20], values[5:21]))
    assert values[20:] == [pytest.approx(0.1)] * 5
