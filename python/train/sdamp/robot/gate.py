"""The state-dependent gate of the paper (Eq. gate) and the locomotion condition v_hat.

The gate routes a transition (s_t, s_t+1) by its first state: rec when |g_z + 1| > threshold,
loco otherwise, where g_z is the z component of the unit gravity vector in the pelvis frame
(g_z = -1 upright, 0 lying on the side/face, +1 upside down). The paper's equation uses 0.6.
|g_z + 1| = 1 - cos(theta) for a tilt theta, so 0.6 is theta = acos(0.4) = 66.4 deg; the paper's
"about 37 deg" is sin(theta) = 0.6, i.e. |g_xy| > 0.6. ``tilt_deg_of_threshold`` converts.

``gate_signal`` and ``route_rec`` take torch tensors or numpy arrays alike (the env, the motion
library and the evaluation use them on numpy), so this module needs no torch at import time.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import torch

REC = 1
LOCO = 0

GATE_THRESHOLD = 0.6
"""The paper's gate threshold on |g_z + 1| (rec above it), the one place it is typed: the AMP
config, the env's fallen criterion, the motion library and the evaluation default to it."""


def gate_signal(gravity_z: torch.Tensor) -> torch.Tensor:
    """|g_z + 1| of the projected gravity's z component.

    Args:
        gravity_z: unit gravity in the pelvis frame, z component. Shape: (N,). Unitless, in [-1, 1].

    Returns:
        The gate signal, in [0, 2]. Shape: (N,).
    """
    return abs(gravity_z + 1.0)


def route_rec(gravity_z: torch.Tensor, threshold: float) -> torch.Tensor:
    """True where the transition goes to D_rec: |g_z + 1| > threshold (strict, as in the paper).

    Args:
        gravity_z: z component of unit gravity in the pelvis frame at s_t. Shape: (N,).
        threshold: gate threshold on |g_z + 1| (paper: 0.6).

    Returns:
        Bool mask, True = rec, False = loco. Shape: (N,).
    """
    return gate_signal(gravity_z) > threshold


def v_hat(v_cmd_x: torch.Tensor, v_max: float) -> torch.Tensor:
    """Normalized forward command clip(v_cmd_x / v_max, 0, 1): the condition of D_loco.

    Backward commands (v_cmd_x < 0) give 0, i.e. the walk clip.

    Args:
        v_cmd_x: commanded forward velocity in the base heading frame, m/s. Shape: (N,).
        v_max: speed that maps to 1 (the run clip only), m/s; must be > 0.

    Returns:
        v_hat in [0, 1]. Shape: (N,).
    """
    if not v_max > 0.0:
        raise ValueError(f"amp.v_max must be > 0 m/s, got {v_max}")
    return (v_cmd_x / v_max).clamp(0.0, 1.0)


def tilt_deg_of_threshold(threshold: float) -> float:
    """Tilt from vertical (deg) at which |g_z + 1| = 1 - cos(theta) equals ``threshold``."""
    return math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - threshold))))
