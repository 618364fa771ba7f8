"""``tpf-sci nastran-deck --out FILE [--design FILE.toml]``: the TPF SCI FE model as a NASTRAN
SOL 103 deck (the deck needs no FE solution, so ``--cache`` is only checked, never used)."""

from __future__ import annotations

from pathlib import Path

from models.structure.nastran import write_deck
from tpf_sci.design.vector import ConstantsVector, DesignVector
from tpf_sci.structure.spacecraft import build_spacecraft

__all__ = ["write_design_deck", "write_nominal_deck"]


def write_nominal_deck(
    out_path: str | Path, mass: str = "consistent", field_format: str = "large"
) -> Path:
    """Write the nominal spacecraft (free-free, SI units) as a NASTRAN bulk-data deck.

    Modes are requested up to ``ConstantsVector().f_max_hz`` with mass-normalised
    eigenvectors printed to the .f06, which ``models.structure.nastran.read_f06`` imports back.

    Parameters
    ----------
    out_path : str or Path
        Deck file to write (atomically).
    mass : {"consistent", "lumped"}
        Mass formulation; "consistent" (our default) writes PARAM COUPMASS 1.
    field_format : {"large", "small"}
        "large" keeps ~14 significant digits (K and M round-trip to 1e-12).

    Returns
    -------
    Path
        The file written.
    """
    return write_design_deck(out_path, DesignVector(), ConstantsVector(), mass, field_format)


def write_design_deck(
    out_path: str | Path,
    design: DesignVector,
    constants: ConstantsVector,
    mass: str = "consistent",
    field_format: str = "large",
) -> Path:
    """Write the spacecraft of ``design`` and ``constants`` as a NASTRAN bulk-data deck.

    Modes are requested up to ``constants.f_max_hz``; see `write_nominal_deck` for the other
    parameters. The title says whether the design is the nominal one.
    """
    nominal = design == DesignVector() and constants == ConstantsVector()
    spacecraft = build_spacecraft(design, constants)
    return write_deck(
        spacecraft.model,
        out_path,
        constants.f_max_hz,
        mass=mass,
        field_format=field_format,
        title=f"TPF SCI {'nominal' if nominal else 'design'} (tpf-sci)",
    )
