"""The Python face of the native core's Moreau–Jean stepper (DESIGN §2): settings, state, runs."""

from .moreau import INPUT_HOLDS, JUMP_OPTIONS, ContactSolverOptions, MoreauJean

__all__ = ["ContactSolverOptions", "MoreauJean", "JUMP_OPTIONS", "INPUT_HOLDS"]
