"""The KAIST drone fault dataset's file names as labels (Yi, Choi, Lee, ICSV 2023).

Files are named ``{drone}_{maneuver}_{state}_...`` with state ``N`` (normal), ``PC1``-``PC4``
(propeller k cut) or ``MF1``-``MF4`` (motor k faulty).
"""

from __future__ import annotations

import re

KAIST_NAME = re.compile(r"^(?P<drone>[^_]+)_(?P<maneuver>[^_]+)_(?P<state>N|MF[1-4]|PC[1-4])(_|$)",
                        re.IGNORECASE)


def kaist_fields(name: str, include_motor_faults: bool = False):
    """Row fields from a KAIST file name, or the reason to skip it.

    N: healthy; PCk: propeller k cut (faulty, condition prop_cut); MFk: motor k faulty, which is
    not a propeller fault, so it is left out unless asked for (condition motor_fault).
    """
    match = KAIST_NAME.match(name)
    if not match:
        return "name does not follow the KAIST layout {drone}_{maneuver}_{N|MF1-4|PC1-4}_..."
    state = match["state"].upper()
    fields = {"airframe": match["drone"]}
    if state == "N":
        return {"label": "healthy", "condition": "healthy", "faulty_rotor": "", **fields}
    if state.startswith("MF") and not include_motor_faults:
        return "motor fault (MF): not a propeller fault; --include-motor-faults keeps it"
    condition = "prop_cut" if state.startswith("PC") else "motor_fault"
    # KAIST numbers rotors 1 to 4; faulty_rotor keeps their number.
    return {"label": "faulty", "condition": condition, "faulty_rotor": int(state[2]), **fields}
