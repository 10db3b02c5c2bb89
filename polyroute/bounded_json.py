"""JSON parsing with bounded nesting and number sizes, for cable files and batch lines.

:func:`json.loads` alone raises ``RecursionError`` on deep nesting and ``ValueError`` on an
integer of more than 4,300 digits; here both are refused up front with the caller's
:class:`~polyroute.errors.PolyrouteError` subclass, whose message states the limit.
"""

from __future__ import annotations

import json
import re
from typing import Any

from polyroute.errors import PolyrouteError

#: Deepest nesting of arrays and objects accepted (a cable file needs 3, a batch case 2-3).
MAX_DEPTH = 64
#: Most digits of an integer literal (an int64 has at most 19).
MAX_INT_DIGITS = 20
#: Most characters of a float literal (a float64 prints in at most 24).
MAX_FLOAT_CHARS = 64

_STRINGS = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)
_BRACKETS = re.compile(r"[\[\]{}]")


def loads(text: str, *, what: str, error: type[PolyrouteError], max_depth: int = MAX_DEPTH) -> Any:
    """Parse ``text`` as JSON; ``error(message)`` names ``what`` for anything malformed.

    Refused: invalid JSON, nesting deeper than ``max_depth``, integers of more than
    :data:`MAX_INT_DIGITS` digits and float literals longer than :data:`MAX_FLOAT_CHARS`.
    ``NaN``, ``Infinity`` and ``-Infinity`` parse as floats (the callers check finiteness).
    """
    if too_deep(text, max_depth):
        raise error(
            f"{what}: JSON nested deeper than {max_depth} levels; valid: at most {max_depth} "
            f"levels of arrays and objects"
        )
    try:
        return json.loads(text, parse_int=_parse_int, parse_float=_parse_float)
    except _NumberTooLarge as exc:
        raise error(f"{what}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise error(f"{what}: not valid JSON: {exc}") from None
    except (ValueError, RecursionError) as exc:  # defensive: what json itself may still raise
        raise error(f"{what}: not valid JSON: {exc}") from None


def too_deep(text: str, limit: int) -> bool:
    """Whether arrays and objects in ``text`` nest deeper than ``limit`` (strings skipped)."""
    if text.count("[") + text.count("{") <= limit:
        return False
    depth = 0
    for match in _BRACKETS.finditer(_STRINGS.sub('""', text)):
        depth += 1 if match.group() in "[{" else -1
        if depth > limit:
            return True
    return False


class _NumberTooLarge(ValueError):
    pass


def _parse_int(literal: str) -> int:
    digits = len(literal.lstrip("-"))
    if digits > MAX_INT_DIGITS:
        raise _NumberTooLarge(
            f"an integer of {digits} digits; valid: integers of at most {MAX_INT_DIGITS} digits"
        )
    return int(literal)


def _parse_float(literal: str) -> float:
    if len(literal) > MAX_FLOAT_CHARS:
        raise _NumberTooLarge(
            f"a number written with {len(literal)} characters; valid: at most {MAX_FLOAT_CHARS}"
        )
    return float(literal)
