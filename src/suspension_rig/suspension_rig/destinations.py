"""Checks of where a verb will write (a bag directory, an output folder, a figure file), made
before anything runs: a run that can only fail at its end, after minutes of simulation or with
every node started, is refused at once with one line. Pure functions of the file system (they
look, they never create); ``None`` means fine, a string is the reason.
"""

from __future__ import annotations

import os
from pathlib import Path


def _first_existing(path: Path) -> Path:
    parent = path
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    return parent


def _creatable(path: Path, what: str) -> str | None:
    """Why a directory or file at ``path`` (which does not exist) could not be created, or None."""
    anchor = _first_existing(path.parent if path.parent != path else path)
    if not anchor.is_dir():
        return f"{what} {path}: {anchor} is a file, not a directory"
    # os.access says what the kernel would allow (a read-only mount included; root passes mode bits)
    if not os.access(anchor, os.W_OK | os.X_OK):
        return f"{what} {path}: {anchor} is not writable"
    return None


def _holds_bag(folder: Path) -> bool:
    """Whether ``folder`` is a bag: metadata.yaml, or an .mcap named as a recorder names its files
    in a bag directory (``FOLDER_N.mcap``: a bag whose recorder was killed before its metadata).
    A loose recording elsewhere (``~/run.mcap``) does not make its folder a bag. Unreadable: no."""
    stem = f"{folder.name}_"
    try:
        with os.scandir(folder) as entries:
            return any(e.name == "metadata.yaml"
                       or (e.name.startswith(stem) and e.name.endswith(".mcap")
                           and e.name[len(stem):-len(".mcap")].isdigit())
                       for e in entries)
    except OSError:
        return False


def _enclosing_bag(path: Path) -> Path | None:
    """The nearest existing parent of ``path`` that is a bag, or None."""
    for parent in Path(os.path.abspath(path)).parents:
        if parent.is_dir() and _holds_bag(parent):
            return parent
    return None


def bag_destination_problem(path: Path | str, what: str = "record destination") -> str | None:
    """A bag directory must not exist yet, or be an empty writable directory, and no existing
    parent of it may hold a bag.

    A directory holding a bag (metadata.yaml or *.mcap) or anything else is refused: the recorder
    would fail after every node started, and a second run must never mix into a first run's bag.
    A new directory inside a bag (``--record OLD_BAG`` makes OLD_BAG/SCENARIO/LAW) would write a
    bag into the old one, which then reads as neither.
    """
    path = Path(path)
    if path.is_symlink() and not path.exists():
        return f"{what} {path} is a dangling symbolic link"
    enclosing = _enclosing_bag(path)
    if enclosing is not None:
        return f"{what} {path} lies inside the bag {enclosing}: choose a directory outside any bag"
    if path.exists():
        if not path.is_dir():
            return f"{what} {path} exists and is not a directory"
        try:
            entries = sorted(p.name for p in path.iterdir())
        except OSError as exc:
            return f"{what} {path} cannot be read: {exc.strerror or exc}"
        if "metadata.yaml" in entries or any(name.endswith(".mcap") for name in entries):
            return f"{what} {path} already holds a bag: choose a new directory (or remove it)"
        if entries:
            return f"{what} {path} is not empty ({len(entries)} entries): choose a new directory"
        if not os.access(path, os.W_OK | os.X_OK):
            return f"{what} {path} is not writable"
        return None
    return _creatable(path, what)


def output_dir_problem(path: Path | str, what: str = "output directory") -> str | None:
    """An output folder (reports, figures, logs) may exist (files are replaced) but must be a
    writable directory, or creatable."""
    path = Path(path)
    if path.exists():
        if not path.is_dir():
            return f"{what} {path} exists and is not a directory"
        if not os.access(path, os.W_OK | os.X_OK):
            return f"{what} {path} is not writable"
        return None
    return _creatable(path, what)


def output_file_problem(path: Path | str, what: str = "output file") -> str | None:
    """A file to write: not a directory, writable if it exists, else its folder creatable."""
    path = Path(path)
    if path.is_dir():
        return f"{what} {path} is a directory"
    if path.exists():
        if not os.access(path, os.W_OK):
            return f"{what} {path} is not writable"
        return None
    return _creatable(path, what)


def check_bag_destination(path: Path | str, what: str = "record destination") -> None:
    """``ValueError`` with ``bag_destination_problem``'s reason (for callers that raise)."""
    problem = bag_destination_problem(path, what)
    if problem:
        raise ValueError(problem)
