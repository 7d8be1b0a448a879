"""Values on the report pages as an engineer writes them (qualify/sinks/values.py)."""

from __future__ import annotations

import math

import pytest

from qualify.sinks.values import MISSING, number, setting, window_text


@pytest.mark.parametrize(
    ("value", "unit", "text"),
    [
        (0.028002779995163117, "%", "0.028 %"),
        (0.40017, "deg", "0.4002 deg"),
        (-0.032436, "Nm", "-0.03244 Nm"),
        (2.5e-05, "Nm", "2.5×10⁻⁵ Nm"),
        (1.857e-08, "", "1.857×10⁻⁸"),
        (12345.6, "Hz", "12346 Hz"),
        (2.5e6, "", "2.5×10⁶"),
        (0.0, "V", "0 V"),
        (3, "", "3"),
        (None, "Nm", MISSING),
        (math.nan, "Nm", MISSING),
        (math.inf, "Nm", "∞ Nm"),
        (-math.inf, "", "-∞"),
    ],
)
def test_a_measured_value_has_four_significant_digits_and_its_unit(value, unit, text) -> None:
    assert number(value, unit) == text


@pytest.mark.parametrize(
    ("value", "text"),
    [
        (None, "none"),
        (True, "yes"),
        (False, "no"),
        (1048576.0, "1048576"),  # an encoder's counts: exact, not 1.04858e+06
        (2e6, "2000000"),
        (2.7675515519665206, "2.76755"),  # a drawn value: 6 significant digits
        (5.7325, "5.7325"),  # as configured
        (0.0244140625, "0.0244141"),
        (1e-05, "1×10⁻⁵"),
        (1.5e-06, "1.5×10⁻⁶"),
        (2882744023523087010, "2882744023523087010"),  # a seed
        ([4, 0.01], "4, 0.01"),
        ([], "none"),
        ([None, True, "afsmc"], "none, yes, afsmc"),
        ([[0, 1.5], [2, 3]], "0, 1.5; 2, 3"),
        ("manoeuvre", "manoeuvre"),
        (math.nan, MISSING),
    ],
)
def test_a_setting_is_written_as_configured_without_python_spellings(value, text) -> None:
    assert setting(value) == text


@pytest.mark.parametrize(
    ("start", "end", "text"),
    [
        (0.5, None, "0.5 s to the end"),
        (12.0, 15.0, "12 s to 15 s"),
        (None, 2.0, "0 s to 2 s"),
        (0.25, 0.3125, "0.25 s to 0.3125 s"),
    ],
)
def test_a_window_reads_from_its_start_to_its_end(start, end, text) -> None:
    assert window_text(start, end) == text
