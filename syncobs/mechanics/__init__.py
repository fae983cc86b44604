"""The Python face of the native core's Moreau–Jean stepper (DESIGN §2): settings, state, runs."""

from .moreau import JUMP_OPTIONS, ContactSolverOptions, MoreauJean

__all__ = ["ContactSolverOptions", "MoreauJean", "JUMP_OPTIONS"]
