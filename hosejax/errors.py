"""The errors a user can fix: one base class, and the exit code each kind ends the command with.

Everything a user got wrong (a malformed config, a missing file, a parameter out of range, an image with
no tube in it) raises a subclass of `UserError`; the command line prints its message as one line and exits
with its `exit_code` (2 unless the class says otherwise). Inside jitted, vmapped code failures are data
(status codes per point), never exceptions.
"""

from __future__ import annotations

__all__ = ["UserError", "ParameterError", "ConfigError", "EXIT_FAILURE", "EXIT_USAGE"]

EXIT_FAILURE = 1
EXIT_USAGE = 2


class UserError(Exception):
    """A mistake in what was asked for: reported as one line, with exit code `exit_code`."""

    exit_code: int = EXIT_USAGE


class ParameterError(UserError, ValueError):
    """A parameter value is outside the model's valid range (or not a finite number)."""


class ConfigError(UserError, ValueError):
    """A config that cannot run; the message names the file, line and key and what to fix."""
