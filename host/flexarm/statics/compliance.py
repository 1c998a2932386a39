"""Bicchi & Melchiorri eq. 11: the compliance of a slender link."""

from __future__ import annotations

import numpy as np

__all__ = ["link_compliance"]


def link_compliance(length: float, EA: float, EJy: float, EJz: float, GJo: float) -> np.ndarray:
    """6x6 compliance of a cantilever of `length` along x: (dd, dtheta) = C (f, m) at its free end
    (Bicchi & Melchiorri eq. 11).

    EJz governs bending in the x-y plane (deflection along y), EJy bending in x-z. The paper's
    first entry 1/EA lacks the length (OCR); it is L/EA. Infinite stiffness means rigid.
    """
    L = length
    C = np.zeros((6, 6))
    C[0, 0] = L / EA
    C[1, 1], C[1, 5], C[5, 1], C[5, 5] = L**3 / (3 * EJz), L**2 / (2 * EJz), L**2 / (2 * EJz), L / EJz
    C[2, 2], C[2, 4], C[4, 2], C[4, 4] = L**3 / (3 * EJy), -(L**2) / (2 * EJy), -(L**2) / (2 * EJy), L / EJy
    C[3, 3] = L / GJo
    return C
