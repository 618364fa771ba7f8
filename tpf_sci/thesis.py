"""Published values of the thesis (LoBosco 2004), for side-by-side comparison only.

Nothing in the model is tuned to these numbers; reports print them beside ours.
"""

from __future__ import annotations

__all__ = ["TABLE_7_1", "TABLE_7_2", "TABLE_7_4", "TABLE_7_4_OUTPUTS"]

#: Table 7.1: first six flexible modes (mode number, Hz, description).
TABLE_7_1 = (
    (7, 1.2121, "1st bending about y-axis"),
    (8, 1.243, "1st bending about z-axis"),
    (9, 3.3983, "2nd bending about z-axis with mirror tilt"),
    (10, 3.744, "2nd bending about y-axis"),
    (11, 3.7939, "Torsion mode. Apertures 1&2 in phase, 3&4 in phase"),
    (12, 4.437, "Torsion mode. Apertures 1&4 in phase, 2&3 in phase"),
)

#: Table 7.2: mass breakdown, kg.
TABLE_7_2 = {
    "truss": 585.0,
    "bus": 520.0,
    "combiner": 430.0,
    "rwa": 32.0,
    "collectors": 639.0,
    "total": 2206.0,
}

#: The three outputs Table 7.4 lists, in its units (nm, nrad, um).
TABLE_7_4_OUTPUTS = ("OPD12", "DWTx12", "DBSx12")

#: Table 7.4: nominal RMS per model, (OPD12 nm, DWTx12 nrad, DBSx12 um).
TABLE_7_4 = {
    "OL": (62.14, 1090.0, 62.47),
    "CL_ACS": (62.16, 1090.0, 62.48),
    "CL_OC": (12.28, 203.0, 17.25),
    "CL_SN_OC": (12.31, 204.0, 17.25),
    "CL_ACS_OC": (12.28, 203.0, 17.25),
    "CL_ACS_SN_OC": (12.31, 204.0, 17.26),
    "OL_ISO": (53.04, 909.0, 14.01),
    "CL_ISO_ACS": (53.08, 909.0, 14.01),
    "CL_ISO_OC": (4.22, 94.0, 2.84),
    "CL_ISO_SN_OC": (4.29, 97.0, 2.87),
    "CL_ISO_ACS_OC": (4.22, 94.0, 2.84),
    "CL_ISO_ACS_SN_OC": (4.29, 97.0, 2.87),
}
