"""One table of a settings file, read with its path and dotted key at hand: every settings reader's
one-line errors, ``<file>: key '<dotted.key>': <expected>, got <value>``, are written once, here.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from .toml_files import ParamsError, toml_key

_SHOWN_LENGTH = 60   # longest value text in a message; longer ones are cut


def shown_value(value) -> str:
    """`value` as an error message shows it: its repr, cut to `_SHOWN_LENGTH` characters."""
    text = repr(value)
    return text if len(text) <= _SHOWN_LENGTH else text[:_SHOWN_LENGTH - 3] + "..."


def number_text(number: float) -> str:
    """A number as messages write it: ``%g``, with ``1e6`` and ``1e-5`` rather than ``1e+06`` and ``1e-05``."""
    text = f"{number:g}"
    mantissa, e, exponent = text.partition("e")
    return f"{mantissa}e{int(exponent)}" if e else text


def typed(value) -> str:
    """`value` with its type, as an error message shows it: ``str 'abc'``."""
    return f"{type(value).__name__} {shown_value(value)}"


def is_number(value) -> bool:
    """Whether `value` is an int or a float (a bool is not a number here)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def as_float(value: int | float) -> float:
    """float(value); an integer too large for a float is infinite."""
    try:
        return float(value)
    except OverflowError:
        return math.inf


@dataclass(frozen=True)
class Range:
    """The values a setting may take: an interval of finite numbers, its unit, and in a few words why.

    Attributes
    ----------
    low, high : float
        The ends, both finite.
    unit : str
        The unit as messages write it ("kg", "Hz"); "" for none.
    why : str
        What the ends are, in a few words ("a toy to a car"); "" for none.
    low_open : bool
        The low end itself excluded (a value must be > low).
    high_open : bool
        The high end itself excluded (a value must be < high).
    """

    low: float
    high: float
    unit: str = ""
    why: str = ""
    low_open: bool = False
    high_open: bool = False

    def holds(self, value: float) -> bool:
        """Whether the finite number `value` is in the range."""
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return above and below

    def text(self, noun: str = "a number") -> str:
        """The range as messages write it: ``a number in [0.001, 1000] kg (a toy to a car)``."""
        ends = (f"{'(' if self.low_open else '['}{number_text(self.low)}, {number_text(self.high)}"
                f"{')' if self.high_open else ']'}")
        return f"{noun} in {ends}" + (f" {self.unit}" if self.unit else "") + (f" ({self.why})" if self.why else "")


class SettingsTable:
    """One table of a settings file, read with its file path and dotted key at hand.

    Every reader raises `ParamsError` with one line naming the file and the full dotted key, so
    that each kind of message is written once, here.
    """

    def __init__(self, path: Path, values: dict, key: str = ""):
        self.path = path
        self.values = values
        self.key = key

    def dotted(self, name: str) -> str:
        """The full dotted key of `name` in this table, as messages write it."""
        part = toml_key(name)
        return f"{self.key}.{part}" if self.key else part

    def error(self, name: str, text: str) -> ParamsError:
        """The one-line `ParamsError` for key `name`: ``<file>: key '<dotted.key>': <text>``."""
        return ParamsError(f"{self.path}: key '{self.dotted(name)}': {text}")

    def only(self, names: Iterable[str], unknown: str = "unknown") -> SettingsTable:
        """Self, once no key is outside `names`."""
        names = tuple(names)
        for name in self.values:
            if name not in names:
                raise self.error(name, f"{unknown}; expected only {', '.join(names)}")
        return self

    def get(self, name: str, expected: str):
        """The raw value of `name`; a missing key is an error saying what was `expected`."""
        if name not in self.values:
            raise self.error(name, f"missing; expected {expected}")
        return self.values[name]

    def number(self, name: str, minimum: float | None = 0.0, strict: bool = False) -> float:
        """A finite number >= `minimum` (> when `strict`; any finite one when `minimum` is None)."""
        bound = "" if minimum is None else f" {'>' if strict else '>='} {minimum:g}"
        value = self.get(name, f"a number{bound}")
        if not is_number(value):
            raise self.error(name, f"expected a number{bound}, got {typed(value)}")
        number = as_float(value)
        if not math.isfinite(number) or (minimum is not None and (number < minimum or (strict and number == minimum))):
            raise self.error(name, f"expected a finite number{bound}, got {shown_value(value)}")
        return number

    def within(self, name: str, bounds: Range, noun: str = "a number") -> float:
        """A finite number in `bounds`; the message names the range (and its unit and reason), as
        `noun` in it (``a number in [1, 100000] Hz``)."""
        expected = bounds.text(noun)
        value = self.get(name, expected)
        if not is_number(value):
            raise self.error(name, f"expected {expected}, got {typed(value)}")
        number = as_float(value)
        if not (math.isfinite(number) and bounds.holds(number)):
            raise self.error(name, f"expected {expected}, got {shown_value(value)}")
        return number

    def integer(self, name: str, minimum: int = 1, maximum: int | None = None, why: str = "") -> int:
        """The integer `name`, at least `minimum` and at most `maximum` when given (booleans refused);
        `why` says in a few words what the maximum is, for the message."""
        expected = (f"an integer >= {minimum}" if maximum is None else f"an integer in [{minimum}, {maximum}]"
                    + (f" ({why})" if why else ""))
        value = self.get(name, expected)
        if not isinstance(value, int) or isinstance(value, bool):
            raise self.error(name, f"expected {expected}, got {typed(value)}")
        if value < minimum or (maximum is not None and value > maximum):
            raise self.error(name, f"expected {expected}, got {shown_value(value)}")
        return value

    def choice(self, name: str, choices: tuple[str, ...]) -> str:
        """The string `name`, one of `choices`."""
        expected = f"one of {', '.join(choices)}"
        value = self.get(name, expected)
        if not isinstance(value, str):
            raise self.error(name, f"expected {expected}, got {typed(value)}")
        if value not in choices:
            raise self.error(name, f"expected {expected}, got {shown_value(value)}")
        return value

    def table(self, name: str, expected_keys: tuple[str, ...] | None = None, what: str | None = None) -> SettingsTable:
        """The subtable `name`; with `expected_keys`, one with no other key (each key is checked when read)."""
        if what is None:
            what = "a table" + (f" with {', '.join(expected_keys)}" if expected_keys else "")
        value = self.get(name, what)
        if not isinstance(value, dict):
            raise self.error(name, f"expected {what}, got {typed(value)}")
        table = SettingsTable(self.path, value, self.dotted(name))
        return table if expected_keys is None else table.only(expected_keys)

    def pose(self, name: str, position: Range | None = None, heading: Range | None = None
             ) -> tuple[float, float, float]:
        """The pose `name`: [x, y, delta], three finite numbers; x and y in `position` and delta in
        `heading` when given."""
        expected = "[x, y, delta] of finite numbers" + (
            "" if position is None else f", x and y {position.text('')[1:]}") + (
            "" if heading is None else f", delta {heading.text('')[1:]}")
        value = self.get(name, expected)
        if not (isinstance(value, list) and len(value) == 3
                and all(is_number(v) and math.isfinite(as_float(v)) for v in value)):
            raise self.error(name, f"expected {expected}, got {typed(value)}")
        x, y, delta = (as_float(v) for v in value)
        if not ((position is None or (position.holds(x) and position.holds(y)))
                and (heading is None or heading.holds(delta))):
            raise self.error(name, f"expected {expected}, got {shown_value(value)}")
        return x, y, delta


