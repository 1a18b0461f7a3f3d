"""The closed-loop evaluation: success rates of planners over hairstyles, cases and seeds (the paper's Table II).

Paper, "Closed-loop Goal-conditioned Hair Styling": every unseen hairstyle in 3 cases of messiness, each with 5
random seeds, a budget of 15 steps; an episode succeeds when its relative error CD_strand(current, goal) /
CD_strand(initial, goal) falls below the case's threshold (0.90, 0.70, 0.70). Here each (method, style, case,
seed) is one `hairbot.planning.episode` run; a row per (method, case) gives the success rate, the mean final
and best relative errors and the mean steps and wall time. An episode that cannot start (its messing left the
hair at the goal, `EpisodeError`) is recorded with its reason and left out of the rates.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from hairbot.errors import require
from hairbot.planning.cases import CASES
from hairbot.planning.episode import EpisodeConfig, EpisodeError, run_episode

METHODS = ("mppi", "rule_based")
"""The planners compared."""


@dataclass(kw_only=True, frozen=True)
class PlanningEvalConfig:
    """Which episodes run, and the episode settings they share."""

    methods: tuple[str, ...] = METHODS
    styles: tuple[str, ...] = ("pixie", "curly_bob", "asymmetric_long", "long_blunt_fringe", "tight_curls")
    """Hairstyles (default: unseen ones)."""
    cases: tuple[str, ...] = ("easy", "medium", "hard")
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    """Episode seeds (the paper's 5)."""
    episode: EpisodeConfig = EpisodeConfig()
    """Everything else of each episode (its style, case, seed and method are replaced)."""

    def validate(self) -> "PlanningEvalConfig":
        need = lambda ok, name, expected: require(self, ok, name, expected)  # noqa: E731
        need(len(self.methods) > 0 and all(m in METHODS for m in self.methods), "methods", f"some of {METHODS}")
        need(len(self.styles) > 0, "styles", "at least one hairstyle")
        need(len(self.cases) > 0 and all(c in CASES for c in self.cases), "cases", f"some of {tuple(CASES)}")
        need(len(self.seeds) > 0 and all(isinstance(s, int) for s in self.seeds), "seeds", "at least one int")
        for style in self.styles:
            replace(self.episode, style=style).validate()
        return self

    def episodes(self) -> list[EpisodeConfig]:
        """Every episode, method by method, then case, style and seed."""
        return [
            replace(self.episode, method=m, case=c, style=s, seed=k)
            for m in self.methods
            for c in self.cases
            for s in self.styles
            for k in self.seeds
        ]


def quick_config(**episode) -> PlanningEvalConfig:
    """A few-minute CPU check of the whole protocol: 2 unseen styles, the easy case, one seed, small hair and
    few MPPI samples; `episode` overrides EpisodeConfig fields."""
    from hairbot.planning.mppi import MPPIConfig
    from hairbot.planning.planner import PlannerConfig

    base = EpisodeConfig(
        strands=100,
        vertices=8,
        max_steps=2,
        voxel_points=20000,
        settle_s=0.2,
        replans=0,
        planner=PlannerConfig(mppi=MPPIConfig(num_samples=6, horizon=1, iterations=1)),
    )
    return PlanningEvalConfig(
        styles=("pixie", "a_line_bob"), cases=("easy",), seeds=(0,), episode=replace(base, **episode)
    ).validate()


def evaluate_planning(
    config: PlanningEvalConfig, *, on_episode: Callable[[int, int, dict], None] | None = None
) -> dict:
    """Run every episode -> {"rows": [per (method, case)], "episodes": [per episode], "wall_s"};
    `on_episode(done, total, record)` after each."""
    cfg = config.validate()
    start = time.perf_counter()
    runs = cfg.episodes()
    records = []
    for k, episode in enumerate(runs):
        record = {"method": episode.method, "case": episode.case, "style": episode.style, "seed": episode.seed}
        t0 = time.perf_counter()
        try:
            result = run_episode(episode)
        except EpisodeError as exc:
            record.update(error=str(exc))
        else:
            errors = result.relative_error
            record.update(
                success=result.success,
                stopped=result.stopped,
                threshold=result.threshold,
                steps=len(result.steps),
                final_relative_error=errors[-1],
                best_relative_error=min(errors),
                relative_error=list(errors),
            )
        record["wall_s"] = time.perf_counter() - t0
        records.append(record)
        if on_episode is not None:
            on_episode(k + 1, len(runs), record)
    return {
        "rows": summarise(records, cfg.methods, cfg.cases),
        "episodes": records,
        "wall_s": time.perf_counter() - start,
    }


def summarise(records: Sequence[dict], methods: Sequence[str], cases: Sequence[str]) -> list[dict]:
    """A row per (method, case): episodes run and failed to start, success rate, mean final / best relative
    errors, mean steps and wall time (NaN where no episode ran)."""
    rows = []
    for m in methods:
        for c in cases:
            mine = [r for r in records if r["method"] == m and r["case"] == c]
            ran = [r for r in mine if "error" not in r]

            def mean(key: str, runs: list[dict] = ran) -> float:
                return float(np.mean([r[key] for r in runs])) if runs else float("nan")

            rows.append(
                {
                    "method": m,
                    "case": c,
                    "episodes": len(ran),
                    "not_started": len(mine) - len(ran),
                    "success_rate": mean("success"),
                    "final_relative_error": mean("final_relative_error"),
                    "best_relative_error": mean("best_relative_error"),
                    "steps": mean("steps"),
                    "wall_s": mean("wall_s", mine),
                }
            )
    return rows
