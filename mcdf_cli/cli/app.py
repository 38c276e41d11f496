"""The ``mcdf`` click group: the root command, whose built-in commands are imported on first use.

:mod:`mcdf.cli` is its front door (``mcdf.cli.main``, ``mcdf.cli.cli``): it prepares the process
pool (:func:`mcdf.pipeline.executors.prepare_pool`) before this module and click are imported.
"""

from __future__ import annotations

import importlib
import sys

import click

from mcdf import __version__
from mcdf.cli import COMMANDS
from mcdf.cli.common import CONTEXT, UserError, echo


class McdfGroup(click.Group):
    """The root group: built-in commands imported on first use, plugins' commands on demand."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._plugins_loaded = False

    def list_commands(self, ctx):
        self.load_plugin_commands()
        return list(COMMANDS) + sorted(set(self.commands) - set(COMMANDS))

    def get_command(self, ctx, name):
        if name in COMMANDS and name not in self.commands:
            module, attribute = COMMANDS[name]
            self.add_command(getattr(importlib.import_module(module), attribute), name)
        if name not in self.commands:
            self.load_plugin_commands()
        return self.commands.get(name)

    def load_plugin_commands(self) -> None:
        """Let plugins add their commands (once); a broken plugin is a one-line error."""
        if self._plugins_loaded:
            return
        self._plugins_loaded = True
        from mcdf.errors import McdfError
        from mcdf.pluginmanager import command_plugin_manager

        try:
            command_plugin_manager().hook.mcdf_register_commands(cli=self)
        except McdfError as exc:
            raise UserError(str(exc)) from None

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        """Run; in standalone mode every error, usage errors too, is one line and an exit status."""
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode, **extra)
        try:
            super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click.exceptions.Exit as exc:
            sys.exit(exc.exit_code)
        except click.Abort:
            echo("mcdf: interrupted", err=True)
            sys.exit(130)
        except click.UsageError as exc:
            path = exc.ctx.command_path if exc.ctx else "mcdf"
            echo(f"mcdf: error: {exc.format_message()} (see '{path} --help')", err=True)
            sys.exit(2)
        except click.ClickException as exc:
            exc.show()
            sys.exit(exc.exit_code)
        sys.exit(0)


@click.group(cls=McdfGroup, context_settings=CONTEXT)
@click.version_option(__version__, "-V", "--version", prog_name="mcdf")
def cli():
    """Multi-colour distance fields for sprites, icons and clip art.

    \b
    Quick start:
      mcdf encode sprite.svg -o sprite.mcdf        # RelSDF outline + RegSDF colours
      mcdf render sprite.mcdf -o big.png --scale 4 # crisp at any zoom
      mcdf inspect sprite.mcdf --channels sheet.png
    """


__all__ = ["cli", "McdfGroup", "UserError"]
