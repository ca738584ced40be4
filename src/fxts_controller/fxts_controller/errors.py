"""Exceptions of the fxts controller core."""

from __future__ import annotations

__all__ = ["ConfigError"]


class ConfigError(ValueError):
    """A setting violates its rule; the message names the parameter, the rule and the value."""
