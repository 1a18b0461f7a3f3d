"""The closed-loop test cases: how messy the initial hair is, and when an episode counts as a success.

Paper, "Closed-loop Goal-conditioned Hair Styling": every unseen hairstyle is tested in 3 cases "at different
levels of messiness", each repeated with 5 random seeds, with a budget of 15 steps; success is a relative error
CD_strand(current, goal) / CD_strand(initial, goal) below 0.90, 0.70 and 0.70. The paper does not say how its
initial states were messed. Here a case messes the neat hairstyle with a fixed number of random strokes against
the hair's flow (the dataset's stroke sampler, `hairbot.data.strokes`, with kind "against" only), executed by
the arm in the coupled scene; the messing generator is seeded by (the case's seed, the episode's seed):

    case     strokes   seed   threshold
    easy     1         101    0.90
    medium   2         202    0.70
    hard     4         404    0.70
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from hairbot.errors import ConfigError

CaseName = Literal["easy", "medium", "hard"]


@dataclass(kw_only=True, frozen=True)
class MessCase:
    """One level of messiness and its success threshold."""

    name: str
    """easy | medium | hard."""
    strokes: int
    """Random strokes against the hair's flow that mess the neat hairstyle."""
    seed: int
    """The case's part of the messing generator's seed (the episode's seed is the other)."""
    threshold: float
    """Success: the relative error falls below this (the paper's 0.90 / 0.70 / 0.70)."""


CASES: dict[str, MessCase] = {
    "easy": MessCase(name="easy", strokes=1, seed=101, threshold=0.90),
    "medium": MessCase(name="medium", strokes=2, seed=202, threshold=0.70),
    "hard": MessCase(name="hard", strokes=4, seed=404, threshold=0.70),
}
"""The three cases, by name."""


def mess_case(name: str) -> MessCase:
    """The case called `name`; ConfigError listing the valid names otherwise."""
    if name not in CASES:
        raise ConfigError(f"unknown case {name!r}; valid: {', '.join(CASES)}")
    return CASES[name]
