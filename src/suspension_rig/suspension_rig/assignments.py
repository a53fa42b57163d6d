"""The one ``key=value`` parser of the command line (``--set``, ``--override``, ``--gain``,
``--road-param``, ``--custom-data``) and the one value parser behind it. Pure Python.

Values follow YAML 1.2's core schema for scalars, not PyYAML's YAML 1.1, because 1.1 reads
``1e9`` (no dot) as a *string* and ``yes``/``on`` as booleans: a rate typed as ``1e9`` must be
the number. The rules (``parse_value``):

- integers ``12``, ``-3``, ``+4``, ``0x1f``, ``0o17``; floats ``1.5``, ``1e9``, ``1.5E-3``, ``.5``,
  ``5.``, ``-2e+3``; ``inf``/``.inf``/``-inf`` and ``nan``/``.nan`` are floats too (parameter
  validation then rejects them where a finite number is required, naming the parameter)
- ``true``/``false`` (any case) are booleans; ``yes``, ``no``, ``on``, ``off`` stay strings
- ``null``/``~``/nothing is None (which no parameter accepts, so it is reported, not guessed)
- ``[a, b, c]`` is a list of such scalars (``[]`` the empty list), one level, no nesting
- ``'...'`` or ``"..."`` is the string inside (``'1e9'`` is a string); anything else is the text
  as it is, stripped
"""

from __future__ import annotations

import math
import re
from typing import Any, Iterable

_INT = re.compile(r"[-+]?[0-9]+")
_HEX = re.compile(r"0x[0-9a-fA-F]+")
_OCT = re.compile(r"0o[0-7]+")
_FLOAT = re.compile(r"[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?")
_INF = re.compile(r"[-+]?\.?(inf|Inf|INF)")
_NAN = re.compile(r"\.?(nan|NaN|NAN)")
_KEY = re.compile(r"[A-Za-z_/*][A-Za-z0-9_./*-]*")


class AssignmentError(ValueError):
    """A malformed ``key=value`` or value; the message quotes what was given."""


def parse_scalar(text: str) -> Any:
    """One scalar by the rules of the module docstring."""
    s = text.strip()
    if len(s) >= 2 and s[0] == s[-1] and s[0] in "'\"":
        return s[1:-1]
    if s in ("", "~", "null", "Null", "NULL"):
        return None
    if s.lower() in ("true", "false"):
        return s.lower() == "true"
    if _INT.fullmatch(s):
        return int(s)
    if _HEX.fullmatch(s):
        return int(s[2:], 16)
    if _OCT.fullmatch(s):
        return int(s[2:], 8)
    if _FLOAT.fullmatch(s):
        return float(s)
    if _INF.fullmatch(s):
        return -math.inf if s.startswith("-") else math.inf
    if _NAN.fullmatch(s):
        return math.nan
    return s


def parse_value(text: str) -> Any:
    """A scalar or a one-level ``[a, b]`` list of scalars; AssignmentError for a bad list."""
    s = str(text).strip()
    if s.startswith("[") or s.endswith("]"):
        if not (s.startswith("[") and s.endswith("]")):
            raise AssignmentError(f"value {text!r} is not a list: write [a, b, c]")
        body = s[1:-1].strip()
        if not body:
            return []
        if "[" in body or "]" in body:
            raise AssignmentError(f"value {text!r}: lists of lists are not supported")
        items = [item.strip() for item in body.split(",")]
        if any(not item for item in items):
            raise AssignmentError(f"value {text!r} has an empty list item")
        return [parse_scalar(item) for item in items]
    if s.startswith("{"):
        raise AssignmentError(f"value {text!r}: mappings are not supported, set each key on its own")
    return parse_scalar(s)


def split_assignment(text: str, what: str = "assignment", form: str = "name=value") -> tuple[str, str]:
    """``"a.b=1e9"`` -> ``("a.b", "1e9")``: the key stripped and checked, the value's raw text."""
    key, sep, raw = str(text).partition("=")
    key = key.strip()
    if not sep or not key:
        raise AssignmentError(f"{what} {text!r} must look like {form}")
    if not _KEY.fullmatch(key):
        raise AssignmentError(f"{what} {text!r}: {key!r} is not a parameter name")
    return key, raw


def parse_assignment(text: str, what: str = "assignment", form: str = "name=value") -> tuple[str, Any]:
    """``"a.b=1e9"`` -> ``("a.b", 1e9)``; AssignmentError naming ``what`` and the text."""
    key, raw = split_assignment(text, what, form)
    try:
        return key, parse_value(raw)
    except AssignmentError as exc:
        raise AssignmentError(f"{what} {text!r}: {exc}") from None


def parse_assignments(
    items: Iterable[str], what: str = "assignment", form: str = "name=value"
) -> dict[str, Any]:
    """Many assignments; a key given twice is an error (the last one would silently win)."""
    out: dict[str, Any] = {}
    for text in items:
        key, value = parse_assignment(text, what, form)
        if key in out:
            raise AssignmentError(f"{what} {key} is given twice")
        out[key] = value
    return out
