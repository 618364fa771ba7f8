"""Rigid-body mass properties of an FEModel (like NASTRAN's grid point weight generator)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.structure.assembly import assemble
from models.structure.constraints import rigid_body_modes, skew
from models.structure.errors import FEError
from models.structure.model import FEModel

__all__ = ["MassProperties", "mass_properties"]


@dataclass(frozen=True)
class MassProperties:
    """Total mass (kg), centre of mass (3,) m, and inertia tensor (3, 3) kg m^2 about it."""

    mass: float
    center: np.ndarray
    inertia: np.ndarray


def mass_properties(
    model: FEModel, beam_mass: str = "consistent", shell_mass: str = "consistent"
) -> MassProperties:
    """Mass properties from the assembled mass matrix and the rigid-body motions.

    With R the rigid-body modes about the origin, R^T M R = [[m I, -m [c]x], [m [c]x, I_O]];
    the inertia about the centre is I_O + m [c]x [c]x. The inertia is the tensor
    ``integral (|r|^2 I - r r^T) dm`` (positive products-of-inertia sign convention).
    Beam mass options: "consistent" reproduces rigid-body inertia of the members exactly (except
    the cross-section rotary inertia of bending, neglected); "lumped" puts it at the ends.
    """
    _, M = assemble(model, beam_mass=beam_mass, shell_mass=shell_mass)
    R = rigid_body_modes(model.coordinates)
    Mrr = R.T @ (M @ R)
    mass = float(np.trace(Mrr[:3, :3]) / 3.0)
    if not mass > 0:
        raise FEError("the model has no mass")
    S = -Mrr[:3, 3:] / mass
    center = np.array([S[2, 1], S[0, 2], S[1, 0]])
    Sc = skew(center)
    inertia = Mrr[3:, 3:] + mass * Sc @ Sc
    return MassProperties(mass, center, 0.5 * (inertia + inertia.T))
