"""Typed scenario parameters, parsed from ``--set name=value`` text or given from Python."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

__all__ = ["Param", "resolve", "parse_number", "float_from_text", "int_from_text", "number_option",
           "whole_option"]


@dataclasses.dataclass(frozen=True)
class Param:
    """One scenario parameter.

    Attributes:
      name: The book's symbol, as typed after ``--set``.
      default: Default value (the book's, where it has one).
      unit: Unit, for ``nhsim describe``.
      doc: One line of meaning.
      kind: "float", "pose" (x,y,theta), "choice" or "int".
      choices: Allowed values of a "choice".
      minimum: Smallest allowed value of a number (exclusive when ``strict``).
      strict: Whether ``minimum`` itself is excluded.
    """

    name: str
    default: Any
    unit: str
    doc: str
    kind: str = "float"
    choices: tuple[str, ...] = ()
    minimum: float | None = None
    strict: bool = True

    def parse(self, text: str) -> Any:
        """Value from command-line text; raises ValueError with a one-line reason."""
        if self.kind == "pose":
            parts = text.split(",")
            if len(parts) != 3:
                raise ValueError(f"{self.name} must be x,y,theta (three numbers, m and rad), got {text!r}")
            return self.check(tuple(parse_number(self.name, p) for p in parts))
        if self.kind == "choice":
            return self.check(text)
        return self.check(parse_number(self.name, text))

    def check(self, value: Any) -> Any:
        """Validates a Python value and returns it normalized; raises ValueError."""
        if self.kind == "choice":
            if value not in self.choices:
                raise ValueError(f"{self.name} must be one of {', '.join(self.choices)}, got {value!r}")
            return value
        if self.kind == "pose":
            if isinstance(value, (str, bytes, bytearray)):  # "120" would be read as (1, 2, 0), one character each
                raise ValueError(f"{self.name} must be a pose (x, y, theta): three numbers, not the string {value!r} "
                                 f"(on the command line, --set {self.name}=x,y,theta)")
            try:
                values = tuple(float(v) for v in value)
            except (TypeError, ValueError):
                raise ValueError(f"{self.name} must be a pose (x, y, theta), got {value!r}") from None
            if len(values) != 3 or not all(math.isfinite(v) for v in values):
                raise ValueError(f"{self.name} must be three finite numbers (x, y, theta), got {value!r}")
            return values
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{self.name} must be a number ({self.unit}), got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"{self.name} must be a finite number ({self.unit}), got {value}")
        if self.kind == "int":
            if value != int(value):
                raise ValueError(f"{self.name} must be a whole number, got {value}")
            value = int(value)
        if self.minimum is not None and (value <= self.minimum if self.strict else value < self.minimum):
            bound = ">" if self.strict else ">="
            raise ValueError(f"{self.name} must be {bound} {self.minimum:g} ({self.unit}), got {value:g}")
        return value

    def describe(self) -> str:
        default = ",".join(f"{v:g}" for v in self.default) if self.kind == "pose" else self.default
        extra = f" ({'|'.join(self.choices)})" if self.kind == "choice" else ""
        return f"{self.name:<14} {str(default):<18} {self.unit:<8} {self.doc}{extra}"


def float_from_text(text: str) -> float:
    """``float(text)`` without Python's digit-group underscores ("1_0" would be 10): the one reading
    of a number typed on the command line (infinities and nan pass, for the caller's check).

    Raises:
      ValueError: text that is no number, or holds an underscore.
    """
    if "_" in text:
        raise ValueError(f"could not convert string to float: {text!r} (digits only: no underscores)")
    return float(text)


def int_from_text(text: str) -> int:
    """``int(text)`` without digit-group underscores; raises ValueError as :func:`float_from_text`."""
    if "_" in text:
        raise ValueError(f"invalid literal for int(): {text!r} (digits only: no underscores)")
    return int(text)


def number_option(text: str) -> float:
    """argparse type of a number option: :func:`float_from_text` ("1_0" refused in one line)."""
    import argparse

    try:
        return float_from_text(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"takes a number (digits only), got {text!r}") from None


def whole_option(text: str) -> int:
    """argparse type of a whole-number option: :func:`int_from_text`."""
    import argparse

    try:
        return int_from_text(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"takes a whole number (digits only), got {text!r}") from None


def parse_number(name: str, text: str) -> float:
    """A finite number from command-line text, as Python's ``float`` reads it but without its
    digit-group underscores ("1_0" is refused, not read as 10).

    Args:
      name: What the number is, for the message.
      text: The text.

    Raises:
      ValueError: one line naming ``name`` and the text.
    """
    if "_" in text:
        raise ValueError(f"{name} must be a number, got {text!r} (digits only: no underscores)")
    try:
        value = float_from_text(text)
    except ValueError:
        raise ValueError(f"{name} must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {text!r}")
    return value


def resolve(params: tuple[Param, ...], given: dict[str, Any], *, scenario: str) -> dict[str, Any]:
    """Defaults overridden by ``given`` (already-typed values), each validated."""
    known = {p.name: p for p in params}
    unknown = sorted(set(given) - set(known))
    if unknown:
        raise ValueError(f"unknown parameter {unknown[0]!r} for {scenario}; "
                         f"its parameters are: {', '.join(known)} (see 'nhsim describe {scenario}')")
    return {name: (p.check(given[name]) if name in given else p.default) for name, p in known.items()}
