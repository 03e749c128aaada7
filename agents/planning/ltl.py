"""Task formulas: LTL in the thesis' syntax or Spot's, parsed and checked (thesis 3.1.1).

The thesis writes tasks with ``[]`` (always), ``<>`` (eventually), ``&&``, ``||``, ``!``,
``->``, ``U`` and ``X`` (Def. 3.1.1); Spot's parser reads these and its own spelling (``G``,
``F``, ``&``, ``|``, ``R``, ``W``, ``M``, ``<->``, ``xor``, ``true``/``false``) alike, so
``[]<> R8 && []<> R20`` and ``GF R8 & GF R20`` are the same formula. PSL/SERE operators
parse in Spot but are not LTL and are rejected here.

Every atomic proposition must be a region name (``R1`` ..), a declared region label or a
load state of the action model (`protocol.scenario.Scenario.propositions`); anything else is
a `TaskError` listing the known propositions, so a typo never silently becomes an always-false
proposition.
"""

from __future__ import annotations

import re
from collections.abc import Collection, Iterable
from dataclasses import dataclass

import spot

from agents.planning.errors import TaskError

__all__ = ["Task", "describe_propositions", "parse_task"]

_REGION = re.compile(r"^R([1-9][0-9]*)$")


@dataclass(frozen=True)
class Task:
    """A parsed task: the text as written, Spot's formula and its atomic propositions."""

    text: str
    formula: spot.formula
    propositions: tuple[str, ...]
    """atomic propositions of the formula, sorted."""

    @property
    def spot_text(self) -> str:
        """The formula in Spot's syntax (``GFR8 & GFR20``)."""
        return str(self.formula)

    @property
    def stutter_invariant(self) -> bool:
        """Whether repeating a letter never changes the truth of the task (no ``X`` that
        matters); then staying in a region is invisible to the task, as the tracker assumes."""
        return bool(spot.is_stutter_invariant(self.formula))


def parse_task(text: str, propositions: Iterable[str]) -> Task:
    """Parse ``text`` (thesis or Spot syntax) and check its propositions against the known
    ``propositions`` (any iterable; a `Collection` is used for membership as is). Raises
    `TaskError` naming the column (1-based) and token of a syntax error, a non-LTL operator,
    or the unknown propositions with the known ones."""
    if not isinstance(text, str) or not text.strip():
        raise TaskError(f"task must be a non-empty formula, got {text!r}")
    try:
        formula = spot.formula(text)
    except SyntaxError as exc:
        raise TaskError(f"task {text!r}: {_syntax_message(text, str(exc))}") from None
    if not formula.is_ltl_formula():
        raise TaskError(
            f"task {text!r}: not an LTL formula (PSL/SERE operators such as {{...}} are not "
            "supported; use [] <> X U R W && || ! ->)"
        )
    used = sorted({str(ap) for ap in spot.atomic_prop_collect(formula)})
    known = propositions if isinstance(propositions, Collection) else tuple(propositions)
    unknown = [p for p in used if p not in known]
    if unknown:
        names = ", ".join(repr(p) for p in unknown)
        plural = "s" if len(unknown) > 1 else ""
        raise TaskError(
            f"task {text!r}: unknown proposition{plural} {names} "
            f"(known: {describe_propositions(known)})"
        )
    return Task(text=text, formula=formula, propositions=tuple(used))


def describe_propositions(propositions: Iterable[str]) -> str:
    """The known propositions, short: consecutive region names as a range (``R1..R30``),
    then the labels and load states."""
    props = list(propositions)
    numbers = sorted(int(m.group(1)) for p in props if (m := _REGION.match(p)))
    others = [p for p in props if not _REGION.match(p)]
    parts = []
    if numbers:
        runs = []
        lo = prev = numbers[0]
        for n in [*numbers[1:], None]:
            if n is not None and n == prev + 1:
                prev = n
                continue
            runs.append(f"R{lo}" if lo == prev else f"R{lo}..R{prev}")
            if n is not None:
                lo = prev = n
        parts.append("regions " + ", ".join(runs))
    if others:
        parts.append("labels/load states " + ", ".join(others))
    return "; ".join(parts) if parts else "none"


def _syntax_message(text: str, spot_message: str) -> str:
    """Turn Spot's multi-line diagnostic (blocks of ``>>> text`` / carets / message) into one
    line: the 1-based column and token of the first error, then every block's message."""
    lines = spot_message.strip("\n").splitlines()
    where = ""
    messages: list[str] = []
    for i, line in enumerate(lines):
        if "^" in line and 0 < i < len(lines) - 1 and lines[i - 1].startswith(">>> "):
            message = lines[i + 1].strip().removeprefix("syntax error, ")
            if message not in messages:
                messages.append(message)
            if not where:
                col = line.index("^") - 4
                width = line.count("^")
                if col >= len(text):
                    where = f"column {len(text) + 1} (end of formula)"
                else:
                    token = text[col : col + width].strip() or text[col]
                    where = f"column {col + 1} near {token!r}"
    if not where:
        return "syntax error: " + " ".join(x.strip() for x in lines if x.strip())
    return f"syntax error at {where}: {'; '.join(messages)}"
