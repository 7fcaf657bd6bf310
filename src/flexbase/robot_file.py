"""Robots described by a URDF plus a robot TOML (SPEC section 6), and workspace reach."""

from __future__ import annotations

import numpy as np

from .model import Robot


def reach_of(robot: Robot) -> tuple[np.ndarray, float, float]:
    """Centre (joint 1 with the base at equilibrium) (3,), inner and outer reach of the tip [m]."""
    inner, outer = robot.reach()
    return np.zeros(3), inner, outer
