"""MPPI planning of combing strokes (paper: "Model-based Robot Hair Styling System"): the stroke action space
with its robot feasibility check, the MPPI optimiser, the strand-level cost and the `Planner` that joins them
with a dynamics model, the rule-based baseline (`rule_based`), and the closed-loop episode (`episode`; its
cases in `cases`). Names load their modules on first use."""

from __future__ import annotations

from hairbot._lazy import lazy_exports

_WHERE = {
    "ActionConfig": ".actions",
    "ActionSpace": ".actions",
    "PARAMETERS": ".actions",
    "CASES": ".cases",
    "MessCase": ".cases",
    "CostConfig": ".cost",
    "StrandCost": ".cost",
    "Episode": ".episode",
    "EpisodeConfig": ".episode",
    "EpisodeError": ".episode",
    "EpisodeResult": ".episode",
    "EpisodeStep": ".episode",
    "run_episode": ".episode",
    "MPPI": ".mppi",
    "MPPIConfig": ".mppi",
    "mppi_weights": ".mppi",
    "Planner": ".planner",
    "PlannerConfig": ".planner",
    "PlanResult": ".planner",
    "PlanningError": ".planner",
    "RuleBasedConfig": ".rule_based",
    "RuleBasedPlanner": ".rule_based",
}

__all__ = list(_WHERE)
__getattr__, __dir__ = lazy_exports(__name__, _WHERE, globals())
