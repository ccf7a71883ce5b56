"""Test-only switches that put known-wrong physics back into the plant (issue 12).

The validation must catch each of these when it is reinstated (test/test_validation_mutations.py);
``VehicleModel(..., reinstate_defects=("relative_spin",))`` sets them. Never set in use.
"""

from __future__ import annotations

#: name -> (bit, what is put back)
DEFECTS = {
    "relative_spin": (1, "defect 1: tire slip from the wheel spin relative to its carrier"),
    "frozen_surrogate": (2, "defect 2: outside the fit range the surrogate is frozen at the boundary "
                            "with live derivatives"),
    "step_dependent": (4, "defect 3: sliding-limit rate 1/(3h) and brake stick time 4h (step size in f)"),
    "drive_reaction_on_carrier": (8, "defect 6: an inboard differential's drive-shaft reaction on the carrier"),
}
RELATIVE_SPIN, FROZEN_SURROGATE, STEP_DEPENDENT, DRIVE_REACTION_ON_CARRIER = (v[0] for v in DEFECTS.values())


def defect_mask(names) -> int:
    """Bit mask of the named defects; unknown names raise ValueError."""
    mask = 0
    for n in names or ():
        if n not in DEFECTS:
            raise ValueError(f"unknown defect {n!r}; known: {', '.join(DEFECTS)}")
        mask |= DEFECTS[n][0]
    return mask
