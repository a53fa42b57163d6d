"""The one exception of the bag format and the wording its messages share.

Every failure of a missing, unreadable or damaged bag is a ``BagFormatError`` whose message names
the file and what to do (``rig repair``); the CLI prints it as one line and exits 2.
"""

from __future__ import annotations

from pathlib import Path


class BagFormatError(Exception):
    """A bag that is missing, unreadable or incomplete; the message says which and what to do."""


class BagWriteError(BagFormatError):
    """A bag could not be written (a full disk, a read-only destination); the message names the file."""

def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or "no detail"
    return f"{type(exc).__name__}: {text[:160]}"


def _repair_hint(bag_dir: Path) -> str:
    return f"run `rig repair {bag_dir}`"
