"""The command lines' help format: every option's default, unless its help already says it."""

from __future__ import annotations

import argparse

__all__ = ["DefaultsHelp"]


class DefaultsHelp(argparse.HelpFormatter):
    """Appends ``(default: X)`` to an option's help unless the help names its default already or
    the option has none (None, or a flag that is off)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if ("default" in text or not action.option_strings or action.default is None
                or action.default is False or action.default is argparse.SUPPRESS):
            return text
        return f"{text} (default: %(default)s)"
