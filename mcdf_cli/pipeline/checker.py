"""Type and range checks of config values, each error naming the key and its line."""

from __future__ import annotations

import inspect
import json
import math
import re
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Mapping

from mcdf.colours import parse_colour
from mcdf.errors import McdfError
from mcdf.pipeline.schema import ConfigError
from mcdf.pipeline.toml_lines import find_line
from mcdf.stages import StageRegistry


class Checker:
    """Type and range checks naming the key and its line, collecting every error.

    A bad value (:meth:`number`, :meth:`setting`, :meth:`boolean`, :meth:`choice`,
    :meth:`colour`) or unknown key (:meth:`keys`) is recorded and the check goes on with the
    default; what later checks cannot do without (a missing table, an unknown stage) raises
    :class:`ConfigError`, which :meth:`collect` records around each independent part.
    :meth:`raise_errors` raises them all at once.
    """

    def __init__(self, source: Path | None, text: str | None):
        self.source, self.text = source, text
        self._warnings: list[ConfigError] = []
        self.errors: list[ConfigError] = []

    def record(self, error: ConfigError) -> None:
        self.errors.extend(error.errors)

    @contextmanager
    def collect(self):
        """Record a ConfigError raised in the block (which stops there) and go on after it."""
        try:
            yield
        except ConfigError as exc:
            self.record(exc)

    def raise_errors(self) -> None:
        """Raise every error recorded, in the order of their lines, as one :class:`ConfigError`."""
        if self.errors:
            ordered = sorted({str(e): e for e in self.errors}.values(), key=lambda e: e.line or 0)
            raise ConfigError.of(ordered)

    def warn(self, key: tuple, message: str) -> None:
        """Record a one-line warning ``FILE:LINE: KEY: message`` (a deprecated key, say)."""
        self._warnings.append(self.error(key, message))

    @property
    def warnings(self) -> list[str]:
        """The warnings recorded, in the order of their lines."""
        return [str(w) for w in sorted(self._warnings, key=lambda w: w.line or 0)]

    def error(self, key: tuple, message: str, *, needle: str | None = None) -> ConfigError:
        name = dotted(key)
        return ConfigError(message, source=self.source, key=name or None, line=self.line_of(key, needle))

    def line_of(self, key: tuple, needle: str | None = None) -> int | None:
        if self.text is None or not key:
            return None
        return find_line(self.text, key, needle)

    def table(self, data: Mapping, key: tuple, *, required: bool = False, parent: tuple = ()) -> dict:
        value = data.get(key[-1])
        if value is None:
            if required:
                raise self.error(key, f"missing table [{dotted(key)}]")
            return {}
        if not isinstance(value, dict):
            raise self.error(key, f"must be a table ([{dotted(key)}]), got {type(value).__name__}")
        return value

    def keys(self, table: Mapping, key: tuple, allowed, *, hint: str = "", hidden=()) -> None:
        """Every key of ``table`` is in ``allowed`` or ``hidden`` (accepted, not listed: deprecated names)."""
        for name in table:
            if name not in allowed and name not in hidden:
                import difflib

                close = difflib.get_close_matches(name, list(allowed), n=1)
                maybe = f"; did you mean {close[0]!r}?" if close else ""
                self.record(self.error((*key, name), f"unknown key (allowed: {', '.join(allowed)}){maybe}{hint}"))

    def get(self, table: Mapping, key: tuple, default: Any = None, *, required: bool = False) -> Any:
        if key[-1] in table:
            return table[key[-1]]
        if required:
            raise self.error(key, "missing (required)")
        return default

    def number(self, table, key, default, *, integer=False, lo=None, hi=None, lo_open=False):
        if key[-1] not in table:
            return default
        value = table[key[-1]]
        kind = "an integer" if integer else "a number"
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (integer and not isinstance(value, int)):
            return self._bad(key, f"must be {kind}, got {toml_repr(value)}", default)
        if not integer:
            value = float(value)
            if not math.isfinite(value):
                return self._bad(key, f"must be a finite number, got {value}", default)
        low_bad = lo is not None and (value <= lo if lo_open else value < lo)
        high_bad = hi is not None and value > hi
        if low_bad or high_bad:
            low = "" if lo is None else (f"> {lo:g}" if lo_open else f">= {lo:g}")
            high = "" if hi is None else f"<= {hi:g}"
            return self._bad(key, f"must be {' and '.join(p for p in (low, high) if p)}, got {value:g}", default)
        return value

    def _bad(self, key: tuple, message: str, default):
        """Record that the value at ``key`` is bad; go on with ``default``."""
        self.record(self.error(key, message))
        return default

    def setting(self, table, key, setting, default=None):
        """The value at ``key`` checked with :meth:`mcdf.options.Setting.check`; ``default`` if absent."""
        if key[-1] not in table:
            return default
        value = table[key[-1]]
        try:
            return setting.check(value)
        except ValueError as exc:
            if setting.type is bool:
                ok_type = isinstance(value, bool)
            elif setting.type is float:
                ok_type = isinstance(value, (int, float)) and not isinstance(value, bool)
            else:
                ok_type = isinstance(value, setting.type) and not isinstance(value, bool)
            if not ok_type:
                kind = {int: "an integer", float: "a number", str: "a string", bool: "true or false"}[setting.type]
                message = f"must be {kind}, got {toml_repr(value)}"
                if setting.choices:
                    message = f"must be {setting.describe_range()}, got {toml_repr(value)}"
            elif setting.choices:
                message = f"must be {setting.describe_range()}, got {toml_repr(value)}"
            elif setting.type is float and not math.isfinite(value):
                message = str(exc)
            else:
                kind_less = setting.describe_range().split(" ", 2)[2:]  # "an integer >= 1 ..." -> ">= 1 ..."
                message = f"must be {kind_less[0] if kind_less else setting.describe_range()}, got {value:g}"
            return self._bad(key, message, default)

    def boolean(self, table, key, default: bool) -> bool:
        value = self.get(table, key, default)
        if not isinstance(value, bool):
            return self._bad(key, f"must be true or false, got {toml_repr(value)}", default)
        return value

    def choice(self, table, key, default, choices):
        value = self.get(table, key, default)
        if value not in choices or isinstance(value, bool):
            return self._bad(key, f"must be one of {', '.join(map(str, choices))}, got {toml_repr(value)}", default)
        return value

    def colour(self, table, key, default: str):
        value = self.get(table, key, default)
        if not isinstance(value, str):
            return self._bad(key, f"must be a colour string, got {toml_repr(value)}", parse_colour(default))
        try:
            return parse_colour(value)
        except ValueError as exc:
            return self._bad(key, str(exc), parse_colour(default))

    def stage_name(self, kind: str, name: str, key: tuple, registry: StageRegistry):
        known = registry.names(kind)
        if name not in known:
            raise self.error(key, f"no {kind} stage named {name!r} (available: {', '.join(known) or 'none'}; "
                                  "see 'mcdf plugins list')", needle=name)
        return registry.get(kind, name)

    def stage_params(self, stage, params: dict, key: tuple) -> dict:
        """Check ``params`` against the stage function's keyword parameters and ``check_params``."""
        try:
            signature = inspect.signature(stage.function)
        except (TypeError, ValueError):
            signature = None
        checked = dict(params)
        before = len(self.errors)
        if signature is not None:
            accepted = list(signature.parameters.values())[1:]  # the first is the image
            named = {p.name: p for p in accepted if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}
            takes_any = any(p.kind is p.VAR_KEYWORD for p in accepted)
            for name, value in params.items():
                if name not in named:
                    if takes_any:
                        continue
                    listed = ", ".join(named) or "none"
                    self.record(self.error((*key, name), f"unknown parameter of {stage.kind} stage {stage.name!r} "
                                                         f"(plugin {stage.plugin}; parameters: {listed})"))
                    continue
                with self.collect():
                    checked[name] = self.param_value(stage, named[name], value, (*key, name))
            for name, p in named.items():
                if p.default is p.empty and name not in params:
                    self.record(self.error((*key, "name"), f"{stage.kind} stage {stage.name!r} needs parameter "
                                                           f"{name!r}"))
        if len(self.errors) > before:  # check_params gets only parameters that passed
            return checked
        check = stage.attributes.get("check_params")
        if check is not None:
            try:
                check(**checked)
            except (ValueError, TypeError, McdfError) as exc:
                culprit = next((name for name in checked if re.search(rf"\b{re.escape(name)}\b", str(exc))), None)
                raise self.error((*key, culprit) if culprit else key,
                                 f"{exc} ({stage.kind} stage {stage.name!r}, plugin {stage.plugin})") from None
        return checked

    def param_value(self, stage, parameter, value, key):
        default = parameter.default
        annotation = parameter.annotation if isinstance(parameter.annotation, str) else getattr(
            parameter.annotation, "__name__", "")
        if default is not parameter.empty and default is not None:
            wanted = type(default)
        else:
            wanted = next((t for t in (bool, int, float, str) if re.search(rf"\b{t.__name__}\b", annotation or "")),
                          None)
        if wanted is None or isinstance(value, bool) == (wanted is bool) and isinstance(value, wanted):
            return value
        if wanted is float and isinstance(value, int) and not isinstance(value, bool):
            return float(value)
        if wanted in (tuple, list) and isinstance(value, list):
            return wanted(value)
        names = {bool: "true or false", int: "an integer", float: "a number", str: "a string",
                 tuple: "a list", list: "a list"}
        raise self.error(key, f"must be {names.get(wanted, wanted.__name__)}, got {toml_repr(value)} "
                              f"({stage.kind} stage {stage.name!r}, plugin {stage.plugin})")


def dotted(key: tuple) -> str:
    out = ""
    for part in key:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def toml_repr(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "a list"
    return str(value)
