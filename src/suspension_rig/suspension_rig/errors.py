"""The error the rig's tools raise for their users (library code raises it too, so it lives here
and not in the command line, which only prints it)."""

from __future__ import annotations


class RigError(Exception):
    """An error for the user: printed as one clear line, exit code 2 (or ``code``)."""

    def __init__(self, message: str, code: int = 2) -> None:
        super().__init__(message)
        self.code = code
