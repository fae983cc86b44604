"""The Python face of the native core's Moreau–Jean stepper (docs/design.md §2): settings, state, runs."""

from .moreau import CONTACT_STIFFNESS, INPUT_HOLDS, RECOMMENDED_GATE, RUN_OUTPUTS, ContactSolverOptions, MoreauJean, \
    OnsetGate

__all__ = ["CONTACT_STIFFNESS", "ContactSolverOptions", "MoreauJean", "OnsetGate", "RECOMMENDED_GATE", "INPUT_HOLDS",
           "RUN_OUTPUTS"]
