"""`SolverOptions`: how a `HairSolver` runs its kernels (launch shapes, graph capture, contact grid cells).

The options tune speed, not physics: `SimConfig` holds the physics. None picks the solver's default.
"""

from __future__ import annotations

import dataclasses
import functools
import numbers
import warnings
from dataclasses import dataclass

from hairbot.errors import ConfigError, require


@dataclass(kw_only=True, frozen=True)
class SolverOptions:
    """Execution options of `HairSolver`; `HairSolver(..., options=SolverOptions(...))`."""

    use_graph: bool | None = None
    """Capture the step in a CUDA graph and replay it: None where Warp's memory pool is on (the default),
    True demands the pool, False steps uncaptured. No effect on the CPU."""
    lanes_per_strand: int | None = None
    """CUDA threads that solve one strand, 1..1024 (None: 32, one warp). On the CPU a strand takes one."""
    solve_registers: int | None = None
    """Cap on the CUDA registers per thread of the strand solve, 32..255 (None: the compiler's choice; see
    `kernels.solve_strands`). No effect on the CPU."""
    contact_cells_per_reach: int | None = None
    """n, the inter-strand contact grid's cells per contact distance (cells 2 r / n wide), 1..3: finer cells
    hold fewer candidates beyond reach but cost more lookups. None picks by the density of the first world's
    rest shape and, on CUDA, the batch (`contacts.cells_per_reach`)."""
    contact_threads: int | None = None
    """Threads per querying particle in the inter-strand contact pass, at most the (2 n + 1)^2 rows of cells
    around a particle (None: one per row on CUDA, one on the CPU)."""
    split_sweep: bool = False
    """Run the follow-the-leader sweep and the velocity update in kernels of their own (a thread per strand, a
    thread per particle) instead of at the end of the strand solve, where the serial sweep runs on one lane
    of the strand's block (experimental; `kernels.solve_strands`). The same bits on the CPU."""

    def validate(self) -> SolverOptions:
        """Check every option's range; raises ConfigError naming the option, what it expects and what it got."""

        need = functools.partial(require, self)

        def optional_int(field: str, lo: int, hi: int) -> None:
            value = getattr(self, field)
            need(
                value is None or (isinstance(value, numbers.Integral) and lo <= value <= hi),
                field,
                f"None or in {lo}..{hi}",
            )

        need(self.use_graph in (None, True, False), "use_graph", "None, True or False")
        optional_int("lanes_per_strand", 1, 1024)
        optional_int("solve_registers", 32, 255)
        optional_int("contact_cells_per_reach", 1, 3)
        threads = self.contact_threads
        need(
            threads is None or (isinstance(threads, numbers.Integral) and threads >= 1),
            "contact_threads",
            "None or >= 1",
        )
        need(self.split_sweep in (True, False), "split_sweep", "True or False")
        return self

    def replace(self, **changes) -> SolverOptions:
        return dataclasses.replace(self, **changes).validate()


OPTION_NAMES = tuple(f.name for f in dataclasses.fields(SolverOptions))
"""The `SolverOptions` fields, each also accepted as a (deprecated) keyword argument of `HairSolver`."""


def with_legacy_keywords(options: SolverOptions | None, keywords: dict) -> SolverOptions:
    """`options` (None: the defaults) with the tuning keywords `HairSolver` took before `SolverOptions` applied
    on top, validated. Those keywords still work and warn (DeprecationWarning); any other raises TypeError."""
    unknown = sorted(set(keywords) - set(OPTION_NAMES))
    if unknown:
        raise TypeError(f"HairSolver() got an unexpected keyword argument {unknown[0]!r}")
    if options is None:
        options = SolverOptions()
    elif not isinstance(options, SolverOptions):
        raise ConfigError(f"options: expected a SolverOptions, got {type(options).__name__}")
    if keywords:
        names = ", ".join(sorted(keywords))
        warnings.warn(
            f"HairSolver keyword arguments {names} are deprecated: pass options=SolverOptions({names}=...)",
            DeprecationWarning,
            stacklevel=3,
        )
        options = dataclasses.replace(options, **keywords)
    return options.validate()
