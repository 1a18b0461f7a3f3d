"""The outcome of the safety rules: `CheckResult` per rule and the `SafetyReport` of a trajectory, which raises
`SafetyViolation` for its first failure. Values carry their unit (m, m/s, rad, N, ...)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from hairbot.errors import SafetyViolation


@dataclass(frozen=True)
class CheckResult:
    """One rule's outcome. bound 'max': passes when value <= limit; 'min': when value >= limit."""

    rule: str
    passed: bool
    value: float | None
    limit: float
    unit: str
    bound: str  # "max" | "min"
    sample: int | None = None
    detail: str = ""
    skipped: bool = False

    def to_json(self) -> dict:
        """The outcome as plain JSON types."""
        return {
            "rule": self.rule,
            "passed": self.passed,
            "skipped": self.skipped,
            "value": None if self.value is None else float(self.value),
            "limit": float(self.limit),
            "bound": self.bound,
            "unit": self.unit,
            "sample": self.sample,
            "detail": self.detail,
        }

    def line(self) -> str:
        """One line for a terminal: status, rule, value against limit, sample, detail."""
        status = "skip" if self.skipped else ("PASS" if self.passed else "FAIL")
        if self.value is None:
            return f"{status}  {self.rule:<24} {self.detail}"
        op = "<=" if self.bound == "max" else ">="
        where = f" @ sample {self.sample}" if self.sample is not None else ""
        extra = f"  ({self.detail})" if self.detail else ""
        return f"{status}  {self.rule:<24} {self.value:10.4g} {op} {self.limit:<8.4g} {self.unit}{where}{extra}"


def make_check(
    rule: str, value: float, limit: float, unit: str, bound: str, sample: int | None = None, detail: str = ""
) -> CheckResult:
    """The outcome of rule `rule`: `value` against `limit` (bound "max": value <= limit passes; "min": >=)."""
    passed = bool(value <= limit) if bound == "max" else bool(value >= limit)
    return CheckResult(
        rule=rule,
        passed=passed,
        value=float(value),
        limit=float(limit),
        unit=unit,
        bound=bound,
        sample=None if sample is None else int(sample),
        detail=detail,
    )


@dataclass
class SafetyReport:
    """All rule outcomes for one trajectory."""

    checks: list[CheckResult] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    @property
    def failures(self) -> list[CheckResult]:
        return [c for c in self.checks if not c.passed]

    def get(self, rule: str) -> CheckResult:
        for c in self.checks:
            if c.rule == rule:
                return c
        raise KeyError(f"no check named {rule!r}; have {[c.rule for c in self.checks]}")

    def raise_if_failed(self) -> None:
        for c in self.checks:
            if not c.passed:
                raise SafetyViolation(
                    c.rule,
                    -1 if c.sample is None else c.sample,
                    math.nan if c.value is None else c.value,
                    c.limit,
                    f" {c.unit}".rstrip(),
                )

    def to_json(self) -> list[dict]:
        return [c.to_json() for c in self.checks]

    def lines(self) -> list[str]:
        return [c.line() for c in self.checks]
