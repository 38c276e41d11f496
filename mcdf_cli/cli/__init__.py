"""The ``mcdf`` command line: thin command modules over the library API, loaded when used.

Exit status: 0 on success, 1 when some items of a batch failed, 2 on bad input or usage.
Errors are one line on stderr, never a traceback.

Each command lives in its own module (``mcdf.cli.encode``, ...) and imports numpy, the
encoder and the plugins only when it runs, so ``mcdf --version`` and ``mcdf --help`` start
at once. Commands that plugins add (the ``mcdf_register_commands`` hook) are looked up
only when a name is not one of the built-in commands, or for ``--help``.
"""

from __future__ import annotations

import importlib
import sys

import click

from mcdf import __version__
from mcdf.cli.common import CONTEXT, UserError, echo

#: Built-in commands: name -> (module, attribute). Their order is the order of ``--help``.
COMMANDS = {
    "encode": ("mcdf.cli.encode", "encode_command"),
    "render": ("mcdf.cli.render", "render_command"),
    "inspect": ("mcdf.cli.inspect_file", "inspect_command"),
    "export": ("mcdf.cli.export", "export_command"),
    "import": ("mcdf.cli.export", "import_command"),
    "atlas": ("mcdf.cli.atlas", "atlas_command"),
    "view": ("mcdf.cli.view", "view_command"),
    "pipeline": ("mcdf.cli.pipeline", "pipeline_group"),
    "plugins": ("mcdf.cli.plugins", "plugins_group"),
    "eval": ("mcdf.cli.evaluate", "eval_command"),
}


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


def main(argv=None):
    """Console entry point (``mcdf``)."""
    cli.main(args=argv, prog_name="mcdf")


__all__ = ["cli", "main", "COMMANDS", "UserError"]
