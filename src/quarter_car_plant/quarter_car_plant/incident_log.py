"""Counting repeated incidents without flooding the log: the first few, then every n-th."""

from __future__ import annotations

from typing import Protocol

LOG_FIRST = 10  # log this many of each kind of incident, then every LOG_EVERY-th
LOG_EVERY = 1000


class IncidentLogger(Protocol):
    """A logger with the levels an ``IncidentLog`` may use (an rclpy node's logger, ``logging``'s)."""

    def info(self, message: str, /) -> object:
        """Log ``message`` at info level."""

    def warning(self, message: str, /) -> object:
        """Log ``message`` at warning level."""

    def error(self, message: str, /) -> object:
        """Log ``message`` at error level."""


class IncidentLog:
    """Counts one kind of incident; logs the first ``first`` and then every ``every``-th with its count."""

    def __init__(self, logger: IncidentLogger, what: str, first: int = LOG_FIRST, every: int = LOG_EVERY,
                 level: str = "warning") -> None:
        self.logger = logger
        self.what = what
        self.first = first
        self.every = every
        self.level = level
        self.count = 0

    def __call__(self, message: str) -> None:
        """Count one incident; log it if it is among the first or an every-th one."""
        self.count += 1
        if self.count <= self.first or self.count % self.every == 0:
            last_of_first = self.count == self.first
            suffix = f" (further ones counted, logged every {self.every}-th)" if last_of_first else ""
            getattr(self.logger, self.level)(f"{self.what} #{self.count}: {message}{suffix}")
