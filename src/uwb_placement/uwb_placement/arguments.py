"""argparse types of the bound's inputs, for every program that asks for them (placement, uwb-evaluate,
the main job)."""

from __future__ import annotations

import argparse

from uwb_placement.core.bound import check_sigma


def sigma_argument(text: str) -> float:
    """argparse type: a LOS TDOA noise std in metres within the bound's range."""
    try:
        return check_sigma(float(text))
    except ValueError as error:  # not a number, or out of range
        raise argparse.ArgumentTypeError(f"{error}" if "sigma" in str(error) else f"not a number: {text}") from None
