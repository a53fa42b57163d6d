"""Errors raised by the plant core."""


class PlantDivergedError(FloatingPointError):
    """The integrated state became non-finite; the message names the first bad state."""
