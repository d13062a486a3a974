"""Frozen, validated configuration dataclasses.

Every method has one config object (STYLE rule 4): a frozen dataclass with the
paper's defaults, units in the field names, validated in ``__post_init__`` so
that an invalid config cannot exist. Change one with :func:`dataclasses.replace`.

Constraints are data, kept beside the fields (as scikit-learn's
``_parameter_constraints``), and every violation is reported in one format::

    P3DPConfig.k_percent: expected a number in (0, 100], got 0
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping

from .errors import ConfigError


@dataclasses.dataclass(frozen=True)
class Interval:
    """A numeric constraint; ``closed`` says which ends belong to the interval."""

    low: float | None
    high: float | None
    closed: str = "both"  # "both", "left", "right", "neither"
    integer: bool = False

    def contains(self, value: Any) -> bool:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return False
        if self.integer and not float(value).is_integer():
            return False
        if not math.isfinite(value):
            return False
        lo_ok = self.low is None or (value >= self.low if self.closed in ("both", "left") else value > self.low)
        hi_ok = self.high is None or (value <= self.high if self.closed in ("both", "right") else value < self.high)
        return lo_ok and hi_ok

    def describe(self) -> str:
        kind = "an integer" if self.integer else "a number"
        left = "[" if self.closed in ("both", "left") else "("
        right = "]" if self.closed in ("both", "right") else ")"
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        return f"{kind} in {left}{lo}, {hi}{right}"


@dataclasses.dataclass(frozen=True)
class Options:
    """A choice among fixed strings."""

    choices: tuple[str, ...]

    def contains(self, value: Any) -> bool:
        return isinstance(value, str) and value in self.choices

    def describe(self) -> str:
        return "one of {" + ", ".join(self.choices) + "}"


@dataclasses.dataclass(frozen=True)
class Triple:
    """Three values, each satisfying ``each`` (e.g. per-axis window half-widths)."""

    each: Interval

    def contains(self, value: Any) -> bool:
        return isinstance(value, (tuple, list)) and len(value) == 3 and all(self.each.contains(v) for v in value)

    def describe(self) -> str:
        return f"three values, each {self.each.describe()}"


@dataclasses.dataclass(frozen=True)
class Flag:
    """A boolean."""

    def contains(self, value: Any) -> bool:
        return isinstance(value, bool)

    def describe(self) -> str:
        return "true or false"


@dataclasses.dataclass(frozen=True)
class Pair:
    """A ``(low, high)`` pair with ``low <= high``, each satisfying ``each``."""

    each: Interval

    def contains(self, value: Any) -> bool:
        return (isinstance(value, (tuple, list)) and len(value) == 2 and all(self.each.contains(v) for v in value)
                and value[0] <= value[1])

    def describe(self) -> str:
        return f"a (low, high) pair with low <= high, each {self.each.describe()}"


@dataclasses.dataclass(frozen=True)
class OptionalNumber:
    """``None`` or a number in ``each``."""

    each: Interval

    def contains(self, value: Any) -> bool:
        return value is None or self.each.contains(value)

    def describe(self) -> str:
        return f"null or {self.each.describe()}"


@dataclasses.dataclass(frozen=True)
class Nested:
    """A nested config of the given type."""

    kind: type

    def contains(self, value: Any) -> bool:
        return isinstance(value, self.kind)

    def describe(self) -> str:
        return f"a {self.kind.__name__}"


def positive(integer: bool = False) -> Interval:
    return Interval(0, None, "neither", integer)


def non_negative(integer: bool = False) -> Interval:
    return Interval(0, None, "left", integer)


class ValidatedConfig:
    """Mixin for frozen dataclasses; subclasses set ``_constraints``.

    Every dataclass field must have a constraint (checked here, so a new field
    cannot be added without one), and ``from_dict`` rejects unknown keys.
    """

    _constraints: Mapping[str, Any] = {}

    def __post_init__(self) -> None:
        names = [f.name for f in dataclasses.fields(self)]  # type: ignore[arg-type]
        missing = [n for n in names if n not in self._constraints]
        if missing:  # a programming error, but report it in the same one-line style
            raise ConfigError(f"{type(self).__name__}: fields without a constraint: {', '.join(missing)}")
        for name in names:
            value = getattr(self, name)
            constraint = self._constraints[name]
            if isinstance(value, list):  # tuples are the canonical (hashable) form
                object.__setattr__(self, name, tuple(value))
                value = tuple(value)
            if constraint is None:
                continue
            if not constraint.contains(value):
                raise ConfigError(f"{type(self).__name__}.{name}: expected {constraint.describe()}, got {value!r}")
        self._check()

    def _check(self) -> None:
        """Cross-field checks; override where fields constrain each other."""

    def to_dict(self) -> dict[str, Any]:
        out = {}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            if isinstance(value, ValidatedConfig):
                value = value.to_dict()
            elif isinstance(value, tuple):
                value = list(value)
            out[f.name] = value
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]):
        if not isinstance(data, Mapping):
            raise ConfigError(f"{cls.__name__}: expected a mapping of parameters, got {type(data).__name__}")
        fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        unknown = sorted(set(data) - set(fields))
        if unknown:
            raise ConfigError(
                f"{cls.__name__}: unknown parameter(s) {', '.join(unknown)}; valid: {', '.join(fields)}"
            )
        kwargs = {}
        for name, value in data.items():
            default = fields[name].default
            factory = fields[name].default_factory  # type: ignore[misc]
            template = default if default is not dataclasses.MISSING else (
                factory() if factory is not dataclasses.MISSING else None
            )
            if isinstance(template, ValidatedConfig) and isinstance(value, Mapping):
                # a partial nested mapping overrides the field's own default, key by key
                value = type(template).from_dict({**template.to_dict(), **value})
            kwargs[name] = value
        return cls(**kwargs)


def parse_triple(text: str, owner: str, name: str) -> tuple[int, int, int]:
    """Parse ``"2,2,2"`` into ``(2, 2, 2)`` for CLI flags like ``--guard``."""
    return parse_ints(text, 3, owner, name)  # type: ignore[return-value]


def parse_ints(text: str, count: int, owner: str, name: str) -> tuple[int, ...]:
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = tuple(int(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != count:
        example = "64,256,107,37" if count == 4 else ",".join(["2"] * count)
        raise ConfigError(f"{owner}.{name}: expected {count} integers like {example}, got {text!r}")
    return values
