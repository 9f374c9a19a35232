"""Errors that end a command with one line naming the field and the problem, and exit status 2.

A leaf module (it imports nothing from the package), so that the scenario, the geometry and every
command can raise them without importing each other.
"""
from __future__ import annotations


class UsageError(Exception):
    """A problem with what the user asked for (arguments, or a request the data cannot meet)."""


class ScenarioError(ValueError):
    """Bad input: the message is one line naming the field and the problem."""
