"""Thin re-export kept for old imports: the subcommands now live in :mod:`fjms.cli.campaign`.

Nothing is defined here; use :mod:`fjms.cli.campaign` in new code.
"""

from __future__ import annotations

from .cli.campaign import cmd_campaign, cmd_report, cmd_worst_case, register

__all__ = ["register", "cmd_campaign", "cmd_report", "cmd_worst_case"]
