"""The exceptions hairbot raises. One root, `HairbotError`; each subclass says what failed."""

from __future__ import annotations

import math


class HairbotError(Exception):
    """Root of every error hairbot raises on purpose."""


class ConfigError(HairbotError, ValueError):
    """A configuration value is out of range or inconsistent (message: expected vs received)."""


class HairFileError(HairbotError):
    """A hair file is truncated, has the wrong magic, holds NaNs or is internally inconsistent."""

    def __init__(self, path: object, problem: str):
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class ModelError(HairbotError):
    """A robot or scene model file is missing or does not have the expected elements."""


class SimulationDiverged(HairbotError):
    """The strand solver produced non-finite positions."""

    def __init__(self, world: int, step: int, detail: str = ""):
        self.world = world
        self.step = step
        msg = f"hair simulation diverged in world {world} at step {step}"
        super().__init__(msg + (f": {detail}" if detail else ""))


class UnreachablePose(HairbotError):
    """Inverse kinematics could not reach a tool pose (or only by colliding)."""

    def __init__(self, index: int, residual: float, detail: str = ""):
        self.index = index
        self.residual = residual
        msg = f"tool pose {index} is unreachable (residual {residual:.4g})"
        super().__init__(msg + (f": {detail}" if detail else ""))


class SafetyViolation(HairbotError):
    """A trajectory breaks a safety rule; names the rule, the sample and the value."""

    def __init__(self, rule: str, sample: int, value: float, limit: float, unit: str = ""):
        self.rule = rule
        self.sample = sample
        self.value = value
        self.limit = limit
        super().__init__(
            f"safety rule '{rule}' violated at sample {sample}: {value:.4g}{unit} (limit {limit:.4g}{unit})"
        )


def require(config: object, ok: bool, field: str, expected: str) -> None:
    """Raise `ConfigError("<Type>.<field>: expected <expected>, got <value>")` unless `ok`; a config's
    `validate()` calls it once per rule."""
    if not ok:
        raise ConfigError(f"{type(config).__name__}.{field}: expected {expected}, got {getattr(config, field)!r}")


def require_range(config: object, field: str, lo: float, hi: float) -> None:
    """`require` that `config.<field>` is a finite (low, high) pair with lo <= low <= high <= hi."""
    r = getattr(config, field)
    ok = len(r) == 2 and all(math.isfinite(v) for v in r) and lo <= r[0] <= r[1] <= hi
    require(config, ok, field, f"(low, high) with {lo} <= low <= high <= {hi}")
