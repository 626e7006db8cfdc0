"""Declared, validated ROS parameters that can be changed live.

A node lists its parameters as `Param`s; `ParamSet` declares them (with descriptions, so
`ros2 param describe` explains them), refuses invalid start values with a `ConfigError` that
names every problem, and refuses invalid live changes with a reason while the old value stays.

Whatever a parameter's own check says, a value is refused when its type is not the default's
(an int counts as a float; the declaration is dynamically typed so that rclpy never raises on
a wrong type: ParamSet says what is wrong), when a number's magnitude exceeds `MAX_MAGNITUDE`,
or a string or list is longer than `MAX_LENGTH`. Durations use `duration(hi)`, counts
`integer(lo, hi)`.
"""

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult


class ConfigError(ValueError):
    """Invalid configuration given at start; the message lists what is valid."""


MAX_MAGNITUDE = 1e12  # no parameter of cabrig means anything beyond this (SI units)
MAX_LENGTH = 4096  # characters of a string parameter, items of a list


Check = Callable[[object], str | None]  # returns an error text, or None when valid


@dataclass(frozen=True)
class Param:
    name: str
    default: object
    description: str  # what it is, with its unit
    check: Check | None = None
    read_only: bool = False  # may not change while running


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def positive(v) -> str | None:
    return None if _number(v) and v > 0 else f"must be a finite number > 0, got {v!r}"


def non_negative(v) -> str | None:
    return None if _number(v) and v >= 0 else f"must be a finite number >= 0, got {v!r}"


def finite(v) -> str | None:
    return None if _number(v) else f"must be a finite number, got {v!r}"


def in_range(lo: float, hi: float) -> Check:
    def check(v):
        return None if _number(v) and lo <= v <= hi else f"must be in [{lo}, {hi}], got {v!r}"

    return check


def duration(hi: float, lo: float = 0.0) -> Check:
    """A time span in s, lo <= v <= hi (hi bounds what the node can wait or run)."""
    return in_range(lo, hi)


def integer(lo: int, hi: int) -> Check:
    def check(v):
        ok = isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi
        return None if ok else f"must be an integer in [{lo}, {hi}], got {v!r}"

    return check


def bounded(v) -> str | None:
    """The limits every value obeys (see the module docstring)."""
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        if not abs(v) <= MAX_MAGNITUDE:
            return f"must be a finite number of magnitude <= {MAX_MAGNITUDE:g}, got {v!r}"
    elif isinstance(v, (str, list, tuple)):
        if len(v) > MAX_LENGTH:
            return f"is {len(v)} long (at most {MAX_LENGTH})"
        if isinstance(v, (list, tuple)):
            return next((e for e in map(bounded, v) if e), None)
    return None


def one_of(choices: Sequence[str]) -> Check:
    def check(v):
        return None if v in choices else f"unknown value {v!r}; valid: {', '.join(choices)}"

    return check


def _coerce(p: Param, value):
    """An int given for a float parameter counts as that float."""
    if isinstance(p.default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


class ParamSet:
    """The parameters of one node: `values[name]` always holds a valid value."""

    def __init__(
        self, node, params: Sequence[Param], on_change: Callable[[dict], None] | None = None
    ):
        self._node = node
        self._params = {p.name: p for p in params}
        self._on_change = on_change
        self.values = {}
        problems = []
        for p in params:
            # Floats take ints too (`-p c_sky:=20000`): rclpy would refuse the type change.
            # Dynamically typed: a wrong type given at start or live is ParamSet's to refuse
            # with a reason (rclpy would raise and the node end in a traceback).
            desc = ParameterDescriptor(
                description=p.description, read_only=p.read_only, dynamic_typing=True
            )
            value = _coerce(p, node.declare_parameter(p.name, p.default, desc).value)
            err = self._check(p, value)
            if err:
                problems.append(f"{p.name}: {err}")
            self.values[p.name] = value
        if problems:
            raise ConfigError("invalid parameters:\n  " + "\n  ".join(problems))
        node.add_on_set_parameters_callback(self._on_set)

    @staticmethod
    def _check(p: Param, value) -> str | None:
        if type(value) is not type(p.default):
            return f"must be of type {type(p.default).__name__}, got {value!r}"[:200]
        err = bounded(value)
        if err:
            return err
        return p.check(value) if p.check else None

    def _on_set(self, changes) -> SetParametersResult:
        problems, accepted = [], {}
        for change in changes:
            p = self._params.get(change.name)
            if p is None:
                continue  # not ours (use_sim_time and the like)
            value = _coerce(p, change.value)
            err = "read-only while running" if p.read_only else self._check(p, value)
            if err:
                problems.append(f"{change.name}: {err}")
            else:
                accepted[change.name] = value
        if problems:
            reason = "; ".join(problems)
            self._node.get_logger().warning(f"parameter change refused: {reason}")
            return SetParametersResult(successful=False, reason=reason)
        self.values.update(accepted)
        if accepted and self._on_change:
            self._on_change(accepted)
        return SetParametersResult(successful=True)
