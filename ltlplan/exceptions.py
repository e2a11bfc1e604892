"""The project's own exceptions; the CLI maps each class to a message and an exit code."""

from __future__ import annotations


class LtlplanError(Exception):
    """Base class of every error ltlplan raises on purpose."""

    exit_code = 4


class InputError(LtlplanError):
    """Bad input: a workspace, spec or option that is wrong (exit code 2).

    The message's first line names the file and the key or line, and the fix; ``detail``
    may hold a few more lines (Spot's caret diagram, say).
    """

    exit_code = 2

    def __init__(self, message: str, detail: str = "") -> None:
        super().__init__(message)
        self.detail = detail


class MissingDependencyError(LtlplanError):
    """A required external tool (Spot) cannot be imported."""

    exit_code = 4
