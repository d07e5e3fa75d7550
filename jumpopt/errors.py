"""Exception hierarchy of jumpopt.

Bad input is an exception; a solver that does not converge is a *result* (``success=False``),
not an exception.
"""

from __future__ import annotations


class JumpoptError(Exception):
    """Base class of every error jumpopt raises on purpose."""


class ProblemError(JumpoptError, ValueError):
    """A problem, robot or sweep file is malformed or asks for something impossible.

    The message names the file (when there is one), the key path and, where possible, the fix.
    """


class RobotError(ProblemError):
    """A robot file is malformed, or a plan does not match the robot it claims."""


class PostureError(ProblemError):
    """A requested posture or CoM position cannot be reached by the leg."""


class ResultError(JumpoptError, ValueError):
    """A result folder is missing files or holds corrupt ones."""


class OutputError(JumpoptError, OSError):
    """A file or folder could not be written (the message names it and what failed); the
    previous content of the target is left as it was."""


class MissingDependencyError(JumpoptError, ImportError):
    """An optional extra that a command needs is not installed (the message says which to install)."""
