"""The planning cost: CD_strand to the goal (0 at the goal, batched), the optional stroke penalties, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hairbot.errors import ConfigError
from hairbot.hair.styles import make_hairstyle
from hairbot.metrics import cd_strand
from hairbot.planning.actions import ActionSpace
from hairbot.planning.cost import CostConfig, StrandCost
from hairbot.state import GridConfig, HairState, SegmentConfig, trace_segments, voxelize_strands

GRID = GridConfig(shape=(32, 32, 64), voxel_m=0.0105, origin_m=(-0.168, -0.184, -0.50))
SEGMENTS = SegmentConfig(num_seeds=64, step_m=0.0105)


@pytest.fixture(scope="module")
def pair():
    hair = make_hairstyle("short_crop", num_strands=30, num_vertices=8, seed=0).positions
    moved = hair.copy()
    moved[:, 2:] += np.array([0.01, 0.0, 0.0], np.float32)
    return voxelize_strands(hair, GRID), voxelize_strands(moved, GRID)


def test_the_cost_is_cd_strand_of_the_traced_segments_batched(pair):
    goal, other = pair
    cost = StrandCost(goal, CostConfig(segments=SEGMENTS))
    c = cost(HairState.stack([goal, other, other]))
    assert c.shape == (3,) and float(c[0]) < 1e-9 and float(c[1]) == float(c[2]) > 1e-4  # 0 up to float32 rounding
    by_hand = cd_strand(trace_segments(other, SEGMENTS), trace_segments(goal, SEGMENTS))
    assert float(c[1]) == pytest.approx(by_hand, rel=1e-5)
    bald = HairState(
        occupancy=np.zeros(GRID.shape, bool), orientation=np.zeros((*GRID.shape, 3), np.float32), grid=GRID
    )
    assert math.isinf(float(cost(HairState.stack([bald]))[0]))  # a predicted state with no hair: infinite cost


def test_stroke_penalties_are_off_by_default_and_scale_with_length_and_keepout(pair):
    goal, _ = pair
    crown, forehead = ActionSpace().decode(
        np.array([[90.0, -20.0, 180.0, 0.06, 0.006, 0.08, 30.0], [90.0, 60.0, 0.0, 0.04, 0.006, 0.08, 30.0]])
    )
    assert StrandCost(goal, CostConfig(segments=SEGMENTS)).stroke_penalty([crown, forehead]).tolist() == [0.0, 0.0]
    length = StrandCost(goal, CostConfig(segments=SEGMENTS, length_weight=0.01)).stroke_penalty([crown])
    path = np.linalg.norm(np.diff(crown.tips[1:-1], axis=0), axis=1).sum()
    assert float(length[0]) == pytest.approx(0.01 * path)
    keepout = StrandCost(goal, CostConfig(segments=SEGMENTS, keepout_weight=1e-3)).stroke_penalty([crown, forehead])
    assert float(keepout[0]) == 0.0 and 0.0 < float(keepout[1]) <= 1e-3


def test_a_goal_with_no_hair_or_states_on_another_grid_are_errors(pair):
    goal, _ = pair
    bald = HairState(
        occupancy=np.zeros(GRID.shape, bool), orientation=np.zeros((*GRID.shape, 3), np.float32), grid=GRID
    )
    with pytest.raises(ConfigError, match="^StrandCost: the goal state has no hair"):
        StrandCost(bald)
    with pytest.raises(ConfigError, match=r"states' grid \(64, 64, 128\).*goal's \(32, 32, 64\)"):
        StrandCost(goal, CostConfig(segments=SEGMENTS))(
            HairState.stack([voxelize_strands(np.zeros((2, 4, 3)) + [0, 0, 0.1])])
        )
    with pytest.raises(ConfigError, match=r"^CostConfig\.length_weight: expected a finite value >= 0, got -1"):
        StrandCost(goal, CostConfig(length_weight=-1.0))
