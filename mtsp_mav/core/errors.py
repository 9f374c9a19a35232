"""The error hierarchy: every error the tool raises on purpose is an `MtspError`, whose message is
one line naming the field, file or vehicle and the problem, and whose `exit_status` is what
`mtsp-mav` exits with (`app/cli.main` is the one place that maps errors to exit statuses).

A leaf module (it imports nothing from the package), so that every layer can raise these
without importing another. Each module keeps its own subclass (as MAVSDK-Python gives each
service its own error); the two branches say whose fault it is.
"""
from __future__ import annotations


class MtspError(Exception):
    """An error the tool raises on purpose: a one-line message and an exit status."""

    exit_status = 2   # the command did not do what was asked, and nothing was half-written


class InputError(MtspError):
    """Bad input: a file, a field or an argument that cannot be used as given."""


class OperationError(MtspError):
    """Good input, but a link, a vehicle, a process or a run could not do what was asked."""


class UsageError(InputError):
    """A problem with what the user asked for (arguments, or a request the data cannot meet)."""


class ScenarioError(InputError, ValueError):
    """Bad input: the message is one line naming the field and the problem."""
