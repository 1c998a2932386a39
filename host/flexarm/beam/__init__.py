"""Exact Laplace-domain model of a flexible beam on a DC-motor-driven rack (Sasaki & Inooka),
re-derived, with its inverse dynamics in the time domain.

One concern per module:

- `model`: the beam on the rack (`RackArm`), its boundary-value problem, forward and inverse
  transfer functions, the characteristic function and its right-half-plane poles;
- `bases`: the bounded exponential, Krylov and trigonometric bases of w'''' = beta^4 w;
- `roots`: zeros in a box by the argument principle, refined by Newton's method;
- `task`: the desired tip move and the tip loads as transforms and in time (band-limited);
- `contour`: Hosono's series or the fixed line for the Bromwich integral;
- `inverse`: `inverse_dynamics`, the time signals the tables are made of.

The public names below are importable from `flexarm.beam` itself.
"""

from __future__ import annotations

from .contour import choose_contour, hosono_terms_for
from .inverse import InverseDynamics, inverse_dynamics
from .model import ForwardTF, InverseSolution, InverseTF, RackArm
from .roots import PoleReport
from .task import (
    Piece,
    band_limit,
    ramp,
    ramp_pieces,
    ramp_transform,
    task_transforms,
    tip_move,
    tip_move_pieces,
    tip_move_transform,
)

__all__ = [
    "RackArm",
    "InverseTF",
    "InverseSolution",
    "ForwardTF",
    "PoleReport",
    "Piece",
    "tip_move_pieces",
    "ramp_pieces",
    "tip_move_transform",
    "ramp_transform",
    "tip_move",
    "ramp",
    "task_transforms",
    "band_limit",
    "choose_contour",
    "hosono_terms_for",
    "InverseDynamics",
    "inverse_dynamics",
]
