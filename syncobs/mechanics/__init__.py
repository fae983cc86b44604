"""Set-valued contact laws and the Moreau–Jean kernel (DESIGN §2)."""

from .moreau import JUMP_OPTIONS, ContactSolverOptions, MoreauJean

__all__ = ["ContactSolverOptions", "MoreauJean", "JUMP_OPTIONS"]
