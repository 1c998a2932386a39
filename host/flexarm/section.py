"""The beam's cross-section: the one place where EI, rho A and EA are computed from a config.

A rectangular solid section of width b and thickness h (the `[beam]` section of a rack_arm
config): EI = E b h^3 / 12 (bending in the direction of h), rho A = rho b h, EA = E b h.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["BeamSection", "beam_section"]


@dataclass(frozen=True)
class BeamSection:
    """Stiffnesses and mass per length of the beam (SI)."""

    EI: float  # bending stiffness, N m^2
    rhoA: float  # mass per length, kg/m
    EA: float  # axial stiffness, N
    length: float  # l, m


def beam_section(beam) -> BeamSection:
    """The section of a config's `[beam]` table (fields youngs_modulus, density, width,
    thickness, length)."""
    b = beam
    return BeamSection(
        EI=b.youngs_modulus * b.width * b.thickness**3 / 12.0,
        rhoA=b.density * b.width * b.thickness,
        EA=b.youngs_modulus * b.width * b.thickness,
        length=b.length,
    )
