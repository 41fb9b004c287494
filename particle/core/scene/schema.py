"""Small typed readers for the scene tables: each names the field it reads when it refuses a value."""
from __future__ import annotations

import difflib
import math
from typing import Any, Iterable


class SceneError(ValueError):
    """An invalid scene: the message names the field, the value and what is allowed."""

    def __init__(self, field: str, value: Any, allowed: str):
        self.field, self.value, self.allowed = field, value, allowed
        shown, text = (s if s.isprintable() else s.encode("unicode_escape").decode() for s in (field, allowed))
        try:
            value_text = repr(value)
        except ValueError:                                     # an integer past Python's repr limit
            value_text = f"<an integer of {value.bit_length()} bits>"
        name = f"flag {shown}" if shown.startswith("-") else f"scene field '{shown}'"        # one line
        super().__init__(f"{name} = {value_text}: {text}")

    def __reduce__(self):
        """Pickle by the three fields (a worker process sends its SceneError back whole; by the message
        alone it would not unpickle, and the process pool would break instead of reporting it)."""
        return type(self), (self.field, self.value, self.allowed)


_MISSING = object()


def table(d: Any, path: str) -> dict:
    if not isinstance(d, dict):
        raise SceneError(path, d, "must be a table")
    return d


def keys(d: dict, allowed: Iterable[str], path: str) -> None:
    """Refuse unknown keys (typos must not be silently ignored)."""
    allowed = set(allowed)
    for k in d:
        if k not in allowed:
            near = difflib.get_close_matches(str(k), sorted(allowed), n=1, cutoff=0.6)
            hint = f"did you mean '{near[0]}'? " if near else ""
            raise SceneError(f"{path}.{k}" if path else k, d[k],
                             f"unknown key; {hint}allowed keys here: {', '.join(sorted(allowed))}")


def number(d: dict, key: str, path: str, default: Any = _MISSING, lo: float | None = None,
           hi: float | None = None, lo_open: bool = False, integer: bool = False) -> float:
    f = f"{path}.{key}" if path else key
    if key not in d:
        if default is _MISSING:
            raise SceneError(f, None, "is required")
        if default is not None:          # a default derived from other fields obeys the same limits
            try:
                number({key: default}, key, path, lo=lo, hi=hi, lo_open=lo_open, integer=integer)
            except SceneError as exc:
                raise SceneError(f, default, f"(not given; derived from the other fields) {exc.allowed}") from None
        return default
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise SceneError(f, v, "must be a number" if not integer else "must be an integer")
    if not finite(v):
        raise SceneError(f, v, "must be finite (and within the range of a float)")
    if integer and not float(v).is_integer():
        raise SceneError(f, v, "must be an integer")
    rng = _range_text(lo, hi, lo_open)
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise SceneError(f, v, f"must be {rng}")
    if hi is not None and v > hi:
        raise SceneError(f, v, f"must be {rng}")
    return int(v) if integer else float(v)


def finite(x: int | float) -> bool:
    """A finite number a float can hold (an integer of 330 digits cannot)."""
    try:
        return math.isfinite(x)
    except OverflowError:
        return False


def _range_text(lo, hi, lo_open) -> str:
    left = "" if lo is None else (f"> {lo:g}" if lo_open else f">= {lo:g}")
    right = "" if hi is None else f"<= {hi:g}"
    return " and ".join(p for p in (left, right) if p) or "a number"


def choice(d: dict, key: str, path: str, options: Iterable[str], default: Any = _MISSING) -> str:
    f = f"{path}.{key}" if path else key
    options = list(options)
    if key not in d:
        if default is _MISSING:
            raise SceneError(f, None, f"is required; one of {', '.join(options)}")
        return default
    v = d[key]
    if v not in options:
        raise SceneError(f, v, f"must be one of {', '.join(options)}")
    return v


def string(d: dict, key: str, path: str, default: Any = _MISSING) -> str:
    f = f"{path}.{key}" if path else key
    if key not in d:
        if default is _MISSING:
            raise SceneError(f, None, "is required (a string)")
        return default
    if not isinstance(d[key], str):
        raise SceneError(f, d[key], "must be a string")
    return d[key]


def vector(d: dict, key: str, path: str, n: int, default: Any = _MISSING) -> tuple[float, ...]:
    f = f"{path}.{key}" if path else key
    if key not in d:
        if default is _MISSING:
            raise SceneError(f, None, f"is required (a list of {n} numbers)")
        return default
    v = d[key]
    if (not isinstance(v, list) or len(v) != n
            or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not finite(x) for x in v)):
        raise SceneError(f, v, f"must be a list of {n} finite numbers")
    return tuple(float(x) for x in v)


def boolean(d: dict, key: str, path: str, default: bool) -> bool:
    f = f"{path}.{key}" if path else key
    v = d.get(key, default)
    if not isinstance(v, bool):
        raise SceneError(f, v, "must be true or false")
    return v
