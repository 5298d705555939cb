"""Errors a user can fix: the CLI prints them on one line and exits with code 2."""

from __future__ import annotations


class UserError(Exception):
    """A problem with the user's input (project file, photo, flag); message is one line."""

    exit_code = 2
