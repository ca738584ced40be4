"""Errors raised by the planner package."""

from __future__ import annotations

__all__ = ["ConfigError"]


class ConfigError(ValueError):
    """A planner setting breaks a rule; the message names the parameter and the rule."""
