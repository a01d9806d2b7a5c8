"""The higher-level ``twin`` commands (compare, reproduce, ...), registered for the CLI.

EXTRA_COMMANDS maps a command name to (help, add_arguments(parser, scenario_args), run(args)).
"""

from __future__ import annotations

__all__ = ["EXTRA_COMMANDS"]

EXTRA_COMMANDS: dict = {}
