"""One check of `twip verify`: its name, its verdict and the numbers behind it.

Every check module returns `Check` objects; `twip.verify.verify_report` writes them. A check's `name` is
what a failing `twip verify` prints, so a user can find its section in the report.
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: What a check can detect, as the report names it.
KINDS = {"conclusion": "conclusion (fails on a run or a model that contradicts it)",
         "hypothesis": "hypothesis (a theorem's conditions on the gains and the model)",
         "implementation": "implementation check (the code against its equations)",
         "finding": "finding (informative)"}


@dataclass
class Check:
    """The outcome of one check.

    Attributes
    ----------
    name : str
        Short, stable identifier (``hierarchical-zero-dynamics``), printed on failure.
    title : str
        The section title in the report.
    passed : bool
    summary : str
        One line: what was measured against what.
    lines : list of str
        Markdown lines of the section body (tables, numbers, what the linearization means).
    numbers : dict
        The numbers behind the verdict, for report.json (JSON-serialisable).
    plots : list of str
        File names of the section's figures, relative to the report.
    kind : {"conclusion", "hypothesis", "implementation", "finding"}
        What it can detect (`KINDS`): a theorem's or a design's conclusion contradicted by a run or
        a linearization; a theorem's hypothesis (gain conditions, signs) not met; the code against
        its own equations (an implementation check); or a finding that fails only if it cannot be
        made (the paper-diff).
    outcome : str, optional
        The verdict word of a check that passes by re-checking a stored result which says something
        other than "holds" (a hypothesis REFUTED or UNDECIDED by a branch and bound): `verdict` shows
        it instead of PASS, so that a refutation never reads as a pass. Unset, a pass is PASS.
    """

    name: str
    title: str
    passed: bool
    summary: str
    lines: list[str] = field(default_factory=list)
    numbers: dict = field(default_factory=dict)
    plots: list[str] = field(default_factory=list)
    kind: str = "conclusion"
    outcome: str | None = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"check {self.name}: kind '{self.kind}', expected one of {', '.join(KINDS)}")

    @property
    def verdict(self) -> str:
        if not self.passed:
            return "FAIL"
        return self.outcome or "PASS"

    @property
    def holds(self) -> bool:
        """Passed, and with no other word than PASS (not a re-checked refutation)."""
        return self.passed and self.outcome is None


def fmt(value: float, digits: int = 4) -> str:
    """A number for a report line: `digits` significant digits, complex as a +- bj."""
    if isinstance(value, complex):
        if abs(value.imag) < 1e-12 * max(1.0, abs(value.real)):
            return f"{value.real:.{digits}g}"
        return f"{value.real:.{digits}g} {'+' if value.imag >= 0 else '-'} {abs(value.imag):.{digits}g}j"
    return f"{value:.{digits}g}"
