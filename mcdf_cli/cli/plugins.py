"""``mcdf plugins list``: the installed plugins and the stages they register."""

from __future__ import annotations

import json

import click

from mcdf.cli.common import CONTEXT, UserError
from mcdf.errors import McdfError


@click.group(name="plugins", context_settings=CONTEXT)
def plugins_group():
    """The installed plugins and the stages they register."""


@plugins_group.command(name="list", context_settings=CONTEXT)
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of a table.")
def list_command(as_json):
    """List every registered stage: kind, name, plugin, distribution, version, description.

    \b
    Examples:
      mcdf plugins list
      mcdf plugins list --json | jq '.[] | select(.kind == "flatten")'
    """
    from mcdf.pluginmanager import default_registry, plugin_infos

    try:
        registry = default_registry()
        infos = plugin_infos()
    except McdfError as exc:
        raise UserError(str(exc)) from None
    rows = []
    for stage in registry.all():
        info = infos.get(stage.plugin)
        rows.append({"kind": stage.kind, "name": stage.name, "plugin": stage.plugin,
                     "distribution": info.distribution if info else None,
                     "version": info.version if info else None, "description": stage.description})
    if as_json:
        click.echo(json.dumps(rows, indent=2))
        return
    header = ("KIND", "NAME", "PLUGIN", "DISTRIBUTION", "VERSION", "DESCRIPTION")
    table = [header] + [(r["kind"], r["name"], r["plugin"], r["distribution"] or "-", r["version"] or "-",
                         r["description"]) for r in rows]
    widths = [max(len(row[i]) for row in table) for i in range(len(header) - 1)]
    for row in table:
        click.echo("  ".join(cell.ljust(w) for cell, w in zip(row, widths)) + "  " + row[-1])
