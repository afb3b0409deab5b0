"""Command-line tools (spas-*), and what their parsers share."""

import argparse
import math
import sys
from pathlib import Path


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


def tool_command(script: str, module: str) -> list[str]:
    """The command of a spas console script: the venv's `script` beside this Python, else
    `python -m module`."""
    exe = Path(sys.executable).parent / script
    return [str(exe)] if exe.exists() else [sys.executable, "-m", module]
