"""The test cycle of ISO 230-2: targets, runs, overrun, dwell, as the part program a CNC runs.

The standard's *linear* (standard) test cycle, per axis: ``m`` targets ``P_1 < ... < P_m``
over the measurement travel, approached one after the other in the positive direction,
the last one overrun (so that the axis turns round beyond it and approaches it again from
above), then all approached in the negative direction, the first one overrun; that is one
run, and the test has ``n`` runs (five in the standard).  At each target the axis comes to
rest and dwells while the position is read.

The targets are spaced unevenly: ``P_i = A + (i - 1) p + r_i``, with ``p`` the uniform
interval over ``[A, B]`` and ``r_i`` a different offset at each inner target (the end
targets stay at ``A`` and ``B``), so that an error that repeats along the axis (a screw's
once-per-revolution error, a scale's period) is read at different phases instead of at the
same one every time.  The offsets are drawn from a seeded generator (the scenario's seed)
within :data:`OFFSET_SHARE` of ``p`` and rounded to a micrometre, so a test is reproducible.

The cycle is written as G-code (:meth:`PositioningPlan.program`): ``G1`` moves at the test
feed in exact-stop mode (``G61``) and ``G4 P`` dwells, the program the twin runs
(``trajectory.kind = "file"``) and the one a machine builder would run on the real table
(LinuxCNC reads it as it is).

Examples
--------
>>> plan = PositioningPlan("x", (-40.0, 40.0), targets=5, runs=2, seed=0)
>>> plan.targets_mm.tolist()[0], plan.targets_mm.tolist()[-1]
(-40.0, 40.0)
>>> [(a.run, a.direction, a.target) for a in plan.approaches()][:3]
[(1, '+', 0), (1, '+', 1), (1, '+', 2)]
>>> len(plan.approaches())
20
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import UsageError

__all__ = ["PositioningPlan", "Approach", "OFFSET_SHARE", "DEFAULT_SPAN_MM", "parse_span"]

#: inner targets are offset by up to this share of the interval p
OFFSET_SHARE = 0.3
#: default measurement travel: most of the +-50 mm travel, the overrun inside it
DEFAULT_SPAN_MM = (-45.0, 45.0)


@dataclass(frozen=True)
class Approach:
    """One reading: run j (1..n), direction ``+`` / ``-``, target index i (0..m-1)."""

    run: int
    direction: str
    target: int


def parse_span(text: str | None) -> tuple[float, float]:
    """``--span-mm A:B`` -> (A, B) with A < B (default :data:`DEFAULT_SPAN_MM`)."""
    if text is None:
        return DEFAULT_SPAN_MM
    try:
        a, b = (float(v) for v in text.split(":"))
    except ValueError:
        raise UsageError(f"--span-mm {text!r}: expected A:B in mm, e.g. --span-mm=-45:45 (with the '=' when A is negative)") from None
    if not a < b:
        raise UsageError(f"--span-mm {text}: A must be below B")
    return a, b


@dataclass(frozen=True)
class PositioningPlan:
    """One axis's test cycle (module doc).

    Parameters
    ----------
    axis : str
        ``"x"`` or ``"y"``; the other axis stays at home (``home_mm``).
    span_mm : (float, float)
        The measurement travel [A, B].
    targets : int
        m, the number of targets (the standard: at least five, and five per metre).
    runs : int
        n, runs in each direction (the standard: five).
    feed_mm_min : float
        Feed of the moves between targets.
    dwell_s : float
        Rest at each target; the position is read over its last ``dwell_s - settle_s``.
    settle_s : float
        The part of the dwell left for the axis to settle before it is read.
    overrun_mm : float
        How far beyond the end targets the axis goes before it turns round.
    seed : int
        Draws the targets' offsets.
    home_mm : (float, float)
        The tool point with both carriages at home: ``machine.tool_offset_mm``'s ``[dx, dy]``
        (the program commands the tool point; the carriages sit at it less the offset).  The
        span is the carriages' travel about home, the targets and the other axis's position
        are the tool point's: ``home + P``.  Zero (the default) without a tool offset.
    """

    axis: str
    span_mm: tuple[float, float]
    targets: int = 11
    runs: int = 5
    feed_mm_min: float = 600.0
    dwell_s: float = 1.2
    settle_s: float = 0.5
    overrun_mm: float = 2.0
    seed: int = 0
    home_mm: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self):
        if self.axis not in ("x", "y"):
            raise UsageError(f"--axis {self.axis!r}: x or y")
        if self.targets < 2:
            raise UsageError(f"--targets {self.targets}: at least 2 (the standard asks for 5 or more)")
        if self.runs < 2:
            raise UsageError(f"--runs {self.runs}: at least 2 for a repeatability (the standard asks for 5)")
        if not 0.0 < self.settle_s < self.dwell_s:
            raise UsageError(f"dwell {self.dwell_s:g} s, settle {self.settle_s:g} s: the settle must be shorter "
                             "than the dwell and positive")
        if not 0.0 < self.feed_mm_min <= 3000.0:
            raise UsageError(f"--feed-mm-min {self.feed_mm_min:g}: allowed above 0 up to 3000")
        if self.overrun_mm <= 0.0:
            raise UsageError(f"overrun {self.overrun_mm:g} mm: must be positive (the reversal happens there)")

    @property
    def index(self) -> int:
        """0 for x, 1 for y."""
        return "xy".index(self.axis)

    @property
    def targets_mm(self) -> np.ndarray:
        """P_1 .. P_m (module doc)."""
        a, b = self.span_mm
        p = (b - a) / (self.targets - 1)
        rng = np.random.default_rng([int(self.seed), 230_2, self.index])
        offsets = rng.uniform(-OFFSET_SHARE, OFFSET_SHARE, self.targets) * p
        offsets[[0, -1]] = 0.0
        return np.round(self.home_mm[self.index] + a + p * np.arange(self.targets) + offsets, 3)

    @property
    def other_mm(self) -> float:
        """Where the other axis stays (the tool point's coordinate with its carriage at home)."""
        return float(self.home_mm[1 - self.index])

    @property
    def extent_mm(self) -> tuple[float, float]:
        """Where the axis goes (the tool point): the span and the overrun beyond it."""
        a, b = self.span_mm
        h = self.home_mm[self.index]
        return h + a - self.overrun_mm, h + b + self.overrun_mm

    def approaches(self) -> list[Approach]:
        """Every reading in the order the cycle makes them."""
        m = self.targets
        out = []
        for j in range(1, self.runs + 1):
            out += [Approach(j, "+", i) for i in range(m)]
            out += [Approach(j, "-", i) for i in range(m - 1, -1, -1)]
        return out

    def program(self) -> str:
        """The cycle as a G-code program (module doc), in mm, absolute."""
        name = self.axis.upper()
        other = "Y" if name == "X" else "X"
        lo, hi = self.extent_mm
        p = self.targets_mm
        lines = [f"(ISO 230-2 positioning test of {name}: {self.targets} targets {p[0]:.3f} .. {p[-1]:.3f} mm, "
                 f"{self.runs} bidirectional runs)",
                 f"(dwell {self.dwell_s:g} s at each target, overrun {self.overrun_mm:g} mm, feed "
                 f"{self.feed_mm_min:g} mm/min; written by twin positioning-test)",
                 "G21 G90 G17 G61", f"G1 {name}{lo:.3f} {other}{self.other_mm:g} F{self.feed_mm_min:g}"]
        for j in range(1, self.runs + 1):
            lines.append(f"(run {j})")
            for v in p:
                lines += [f"G1 {name}{v:.3f}", f"G4 P{self.dwell_s:g}"]
            lines.append(f"G1 {name}{hi:.3f}")
            for v in p[::-1]:
                lines += [f"G1 {name}{v:.3f}", f"G4 P{self.dwell_s:g}"]
            lines.append(f"G1 {name}{lo:.3f}")
        lines.append("M30")
        return "\n".join(lines) + "\n"

    def write_program(self, folder: Path) -> Path:
        """``folder/positioning-AXIS.nc`` (the run's ``trajectory.path``)."""
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"positioning-{self.axis}.nc"
        path.write_text(self.program())
        return path

    def to_dict(self) -> dict:
        home = {"home_mm": list(self.home_mm)} if any(self.home_mm) else {}
        return {**home, "axis": self.axis, "span_mm": list(self.span_mm), "targets_mm": self.targets_mm.tolist(),
                "runs": self.runs, "feed_mm_min": self.feed_mm_min, "dwell_s": self.dwell_s,
                "settle_s": self.settle_s, "read_s": self.dwell_s - self.settle_s, "overrun_mm": self.overrun_mm,
                "cycle": "linear (standard) test cycle, overrun at both ends"}
