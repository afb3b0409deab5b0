"""Command-line tools (spas-*), and what their parsers share."""

import argparse
import math


def number_type(lo: float, lo_open: bool = False, kind=float):
    """argparse type: a finite number >= lo (> lo when lo_open), of `kind` (float or int)."""
    def parse(text: str):
        try:
            x = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(x) or x < lo or (lo_open and x == lo):
            raise argparse.ArgumentTypeError(f"expected a finite number {'>' if lo_open else '>='}"
                                             f" {lo:g}, got {text!r}")
        return x
    return parse
