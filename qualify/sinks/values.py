"""Values on the report pages as an engineer writes them, never as Python spells them.

    number(0.0280028, "%")       -> "0.028 %"         measured: 4 significant digits
    number(2.5e-05, "Nm")        -> "2.5×10⁻⁵ Nm"     exponents as powers of ten
    number(None) / number(nan)   -> "—"               missing, or not a number
    number(inf, "Nm")            -> "∞ Nm"
    setting(1048576.0)           -> "1048576"         configured: exact up to 8 digits
    setting(2.7675515519665206)  -> "2.76755"         else 6 significant digits
    setting(None), setting(True) -> "none", "yes"
    window_text(0.5, None)       -> "0.5 s to the end"
    window_text(12.0, 15.0)      -> "12 s to 15 s"

No ``None``, ``True``, ``nan``, ``1e+06`` or ``[12.0, None)`` reaches a page.
"""

from __future__ import annotations

import math
from typing import Any

MISSING = "—"  # a measured value that is missing or not a number
NONE = "none"  # a setting left unset
_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _powers_of_ten(text: str) -> str:
    """``2.5e-05`` as ``2.5×10⁻⁵``; text without an exponent unchanged."""
    if "e" not in text:
        return text
    mantissa, exponent = text.split("e")
    return f"{mantissa}×10{str(int(exponent)).translate(_SUPERSCRIPT)}"


def significant(value: float, digits: int = 4) -> str:
    """A finite number to ``digits`` significant digits, trailing zeros dropped; whole
    numbers up to a million in full (12346, not 1.235×10⁴), smaller than 10⁻⁴ or a million
    and more with a power of ten."""
    if value == 0:
        return "0"
    magnitude = abs(value)
    if 10**digits <= magnitude < 1e6:
        return f"{value:.0f}"
    return _powers_of_ten(f"{value:.{digits}g}")


def number(value: float | None, unit: str = "", digits: int = 4) -> str:
    """A measured or computed value with its unit: ``—`` when missing or not a number."""
    if value is None or isinstance(value, bool) or math.isnan(value):
        return MISSING
    text = ("-∞" if value < 0 else "∞") if math.isinf(value) else significant(value, digits)
    return f"{text} {unit}" if unit else text


def setting(value: Any) -> str:
    """A configured value as written: ``none`` for unset, ``yes``/``no``, numbers exact up
    to 8 significant digits (else 6), lists as their items separated by commas."""
    if value is None:
        return NONE
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return number(value)
        if value.is_integer() and abs(value) < 1e15:
            return str(int(value))
        exact = f"{value:.8g}"
        return _powers_of_ten(exact if float(exact) == value else f"{value:.6g}")
    if isinstance(value, list | tuple):
        rows = any(isinstance(item, list | tuple) for item in value)  # a table: rows by ";"
        return ("; " if rows else ", ").join(setting(item) for item in value) or NONE
    if isinstance(value, dict):
        return "; ".join(f"{k} {setting(v)}" for k, v in value.items()) or NONE
    return str(value)


def window_text(start_s: float | None, end_s: float | None) -> str:
    """An evaluation window: ``0.5 s to the end``, ``12 s to 15 s`` (the end excluded)."""
    start = f"{setting(start_s or 0.0)} s"
    return f"{start} to the end" if end_s is None else f"{start} to {setting(end_s)} s"
