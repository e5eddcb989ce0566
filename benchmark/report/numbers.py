"""How the report prints a number: one function for every table and sentence of the report."""

from __future__ import annotations

import math
from functools import partial

import pandas as pd


def number(value, significant: bool = False) -> str:
    """A measured number as the report prints it, without trailing zeros (100, not 100.0000; 0, not 0.0000).

    `significant` (percentages, seconds): 3 significant digits (0.412, 3.41, 12.3, 1235). Otherwise
    (distances, values set beside shipped references): 4 decimals, 3 significant digits below 0.01. Text
    passes through unchanged (a shipped value keeps exactly its source's digits); a missing value is empty.
    """
    if isinstance(value, str):
        return value
    if value is None or pd.isna(value):
        return ""
    value = float(value)
    if value == 0:
        return "0"
    magnitude = math.floor(math.log10(abs(value)))
    decimals = max(0, 2 - magnitude) if significant or magnitude < -2 else 4
    text = f"{value:.{decimals}f}"
    return text.rstrip("0").rstrip(".") if "." in text else text


def significant(column: str) -> bool:
    """Whether a column holds percentages or seconds (3 significant digits) by its name: `%` in it, or a
    name that ends in ` s`."""
    return "%" in column or column.endswith(" s")


def formatters(df: pd.DataFrame) -> dict:
    """`DataFrame.to_html` formatters: every float column printed by `number`, its digits by its name."""
    return {
        c: partial(number, significant=significant(str(c)))
        for c in df.columns
        if pd.api.types.is_float_dtype(df[c])
    }
