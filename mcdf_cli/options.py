"""Every encode and render setting, defined once: name, type, default, range and help.

The library API takes its keyword defaults from here, the CLI makes its options from here
(:meth:`Setting.click_option`) and the pipeline checks its ``[encode]`` keys with
:meth:`Setting.check`, so one setting has one name everywhere: ``size`` is ``size=`` in
Python, ``--size`` on the command line and ``size`` in TOML. Old names that users may still
write are listed as ``aliases``; they work for one release and warn.

This module imports nothing heavy: the CLI builds its help from it without loading numpy.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

from mcdf.limits import MAX_FIELD_SIZE, MAX_INPUT_PIXELS, MAX_INPUT_SIZE, MAX_RENDER_SIZE

#: Outline channel metrics a file can store ('none': dark strokes stay colour regions), in the
#: order of their codes in the container's PARM chunk.
OUTLINE_METRICS = ("none", "df", "sdf", "relsdf", "relsdf2", "relsdf3")
#: What ``encode(outline_metric=...)`` takes, and the metric each stores: 'relsdf' (the default)
#: and 'relsdf3' store RelSDF 3 (metric code 5, spec 1.6: f / w linear, squared per tap, bicubic,
#: eq. 2 after sampling; docs/outline.md), 'relsdf2' RelSDF 2 (code 4, spec 1.4), 'relsdf1' the
#: paper's logarithmic field (code 3, which a file's PARM names 'relsdf').
ENCODE_OUTLINE_METRICS = ("relsdf", "sdf", "df", "none", "relsdf1", "relsdf2", "relsdf3")
STORED_OUTLINE_METRIC = {"relsdf": "relsdf3", "relsdf1": "relsdf"}
#: Texture layouts (spec section 9.7), in the order of the shader's ``MCDF_LAYOUT`` codes.
LAYOUTS = ("separate", "paper", "packed")
#: What the default outline stage takes as outline: dark strokes, or thin long strokes of any colour too.
LINE_COLOURS = ("dark", "thin")


@dataclass(frozen=True)
class Setting:
    """One user-facing setting.

    Attributes
    ----------
    name : str
        The name everywhere: Python keyword and TOML key; ``--name-with-dashes`` on the CLI.
    type : {int, float, str, bool}
        A bool is a flag on the CLI (``--strict``) and ``true``/``false`` in TOML.
    default : object
        None means "not set": the help says what happens then.
    help : str
    minimum, maximum : float, optional
        Inclusive bounds (``minimum`` exclusive when ``min_open``).
    choices : tuple
        Allowed values, when there is a fixed list.
    flags : tuple of str
        Short CLI forms (``-b``).
    aliases : tuple of str
        Deprecated names of the same setting (API keyword, TOML key and, dashed, CLI flag).
    stage : str, optional
        The built-in stage kind whose parameter this is (``flatten``, ``outline``): the API
        passes it in that stage's options, the pipeline in ``[stages.KIND]``.
    default_help : str, optional
        Shown in help instead of ``default`` (for None or derived defaults).
    metavar : str, optional
    """

    name: str
    type: type
    default: Any
    help: str
    minimum: float | None = None
    maximum: float | None = None
    min_open: bool = False
    choices: tuple = ()
    flags: tuple[str, ...] = ()
    aliases: tuple[str, ...] = ()
    stage: str | None = None
    default_help: str | None = None
    metavar: str | None = None

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")

    def describe_range(self) -> str:
        if self.choices:
            return "one of " + ", ".join(map(str, self.choices))
        low = "" if self.minimum is None else (f"> {self.minimum:g}" if self.min_open else f">= {self.minimum:g}")
        high = "" if self.maximum is None else f"<= {self.maximum:g}"
        if self.type is bool:
            return "true or false"
        kind = {int: "an integer", float: "a number", str: "a string"}[self.type]
        bounds = " and ".join(p for p in (low, high) if p)
        return f"{kind} {bounds}" if bounds else kind

    def check(self, value):
        """``value`` converted to the setting's type; ValueError ('must be ...') when it does not fit."""
        if value is None:
            return None
        if self.type is bool:
            if not isinstance(value, bool):
                raise ValueError(f"must be true or false, got {value!r}")
            return value
        ok_type = (isinstance(value, (int, float)) and not isinstance(value, bool)
                   if self.type is float else isinstance(value, self.type) and not isinstance(value, bool))
        if not ok_type:
            raise ValueError(f"must be {self.describe_range()}, got {value!r}")
        if self.type is float:
            value = float(value)
            if value != value or value in (float("inf"), float("-inf")):
                raise ValueError(f"must be a finite number, got {value}")
        if self.choices and value not in self.choices:
            raise ValueError(f"must be {self.describe_range()}, got {value!r}")
        too_low = self.minimum is not None and (value <= self.minimum if self.min_open else value < self.minimum)
        if too_low or (self.maximum is not None and value > self.maximum):
            raise ValueError(f"must be {self.describe_range()}, got {value:g}")
        return value

    def click_type(self):
        import click

        if self.choices:
            return click.Choice([str(c) for c in self.choices])
        if self.type in (int, float):
            cls = click.IntRange if self.type is int else click.FloatRange
            extra = {"min_open": True} if self.min_open else {}
            return cls(self.minimum, self.maximum, **extra)
        return str

    def click_option(self, **overrides):
        """A ``click.option`` decorator for this setting.

        The deprecated ``aliases`` are API and TOML names only: none of them was ever a flag.
        """
        import click

        flags = [*self.flags, self.flag]
        if self.type is bool:
            return click.option(*flags, self.name, is_flag=True, default=self.default, help=self.help, **overrides)
        show = self.default_help is None and self.default is not None
        text = self.help + (f" [default: {self.default_help}]" if self.default_help else "")
        kwargs = dict(type=self.click_type(), default=self.default, show_default=show, help=text)
        if self.choices and self.type is not str:  # click.Choice gives strings
            kwargs["callback"] = lambda ctx, param, value: None if value is None else self.type(value)
            kwargs["default"] = None if self.default is None else str(self.default)
        if self.metavar:
            kwargs["metavar"] = self.metavar
        kwargs.update(overrides)
        return click.option(*flags, self.name, **kwargs)


class Settings:
    """A group of settings, by name: ``ENCODE.size.default``, ``ENCODE["size"]``."""

    def __init__(self, *settings: Setting):
        self._by_name = {s.name: s for s in settings}
        self._aliases = {a: s.name for s in settings for a in s.aliases}

    def __getattr__(self, name: str) -> Setting:
        try:
            return self.__dict__["_by_name"][name]
        except KeyError:
            raise AttributeError(name) from None

    __getitem__ = __getattr__

    def __iter__(self):
        return iter(self._by_name.values())

    def names(self) -> list[str]:
        return list(self._by_name)

    def canonical(self, name: str) -> str | None:
        """The current name of ``name`` (itself, or the setting it is a deprecated alias of); None if unknown."""
        return name if name in self._by_name else self._aliases.get(name)

    def defaults(self) -> dict[str, Any]:
        return {s.name: s.default for s in self}

    def click_options(self, *names: str):
        """Decorator adding the CLI options of ``names`` in that order (all settings when none are given)."""
        chosen = [self[n] for n in names] if names else list(self)

        def apply(function):
            for setting in reversed(chosen):
                function = setting.click_option()(function)
            return function

        return apply


def renamed(keywords: dict, group: Settings, where: str, *, current: bool = True) -> dict:
    """Map deprecated keyword names in ``keywords`` to current ones, warning for each.

    ``current=False`` accepts only deprecated names (for a function whose current names are
    its own parameters). Any other name is a TypeError, as Python gives for a bad keyword.
    """
    out = {}
    for key, value in keywords.items():
        name = group.canonical(key)
        if name is None or (name == key and not current):
            raise TypeError(f"{where}() got an unexpected keyword argument {key!r}")
        if name != key:
            warnings.warn(f"{where}({key}=...) is deprecated; use {name}=", DeprecationWarning, stacklevel=3)
        out[name] = value
    return out


ENCODE = Settings(
    Setting("size", int, 256, "Longest side of the fields, in texels.", 1, MAX_FIELD_SIZE),
    Setting("input_size", int, None, "Longest side inputs are worked at: SVGs are rasterised at it.",
            1, MAX_INPUT_SIZE, aliases=("svg_size", "target_size"), default_help="2 x --size"),
    Setting("outline_metric", str, "relsdf", "Metric of the outline channel; 'none' keeps dark strokes as "
            "colour regions; 'relsdf' (= 'relsdf3') stores RelSDF 3 (relative distance, bicubic of its "
            "squares, format 1.6), 'relsdf2' RelSDF 2, 'relsdf1' the paper's logarithmic RelSDF.",
            choices=ENCODE_OUTLINE_METRICS),
    Setting("cutoff", float, None, "Default outline cutoff stored in the file.", 0, 1,
            default_help="calibrated to the input's line area"),
    Setting("spread", float, 4.0, "Texels over which DF/SDF and region fields ramp.", 0.5, 64),
    Setting("reach", float, 2.0, "Texels within which regions of different colours get different IDs.", 0.5, 64),
    Setting("relsdf_base", float, 2.0, "RelSDF base b (eq. 1-2).", 1, 1e6, min_open=True, flags=("-b",)),
    Setting("relsdf_rate", float, 10.0, "RelSDF rate r (eq. 1-2).", 0, 1e6, min_open=True, flags=("-r",)),
    Setting("bits", int, 8, "Field sample precision.", choices=(8, 16), aliases=("sample_bits",)),
    Setting("min_region_area", int, 4, "Regions smaller than this many input pixels join their neighbours.",
            1, 1 << 24),
    Setting("merge_threshold", float, None, "Colours closer than this (CIELAB delta E) merge when flattening.",
            0, 200, stage="flatten", default_help="8, raised for lossy sources (JPEG, lossy WebP) from their "
            "measured compression noise"),
    Setting("line_colours", str, "dark", "Outline strokes: dark ones, or also thin, long strokes of any colour "
            "(each line keeps its colour, from the LUT).", choices=LINE_COLOURS, stage="outline"),
    Setting("corners", str, None, "Keep sharp corners where straight region edges meet: the name of a corners "
            "stage ('polygon'), stored as two corner channels (spec 1.5 cRNR, 2 bytes a texel more).",
            default_help="none", metavar="NAME"),
    Setting("max_pixels", int, MAX_INPUT_PIXELS, "Refuse inputs (and SVG renders) of more pixels than this, "
            "before decoding them.", 1, None, metavar="N"),
    Setting("strict", bool, False, "Fail, instead of warning, on an input that is not flat-colour art "
            "(gradients, noise, a lossy source, SVG text not drawn, a tiny input magnified)."),
    Setting("key_colour", str, None, "Make a flat background transparent: 'auto' (the border's colour) or a "
            "colour (white, #f4f4f4, 255,255,255), for JPEGs and screenshots.", default_help="off",
            metavar="auto|COLOUR"),
)

RENDER = Settings(
    Setting("width", int, None, "Output width (height follows the aspect ratio).", 1, MAX_RENDER_SIZE),
    Setting("height", int, None, "Output height (width follows the aspect ratio).", 1, MAX_RENDER_SIZE),
    Setting("scale", float, None, "Output size relative to the source.", 0, 64, min_open=True),
    Setting("cutoff", float, None, "Outline cutoff (higher: thinner).", 0, 1, default_help="the file's"),
    Setting("background", str, "transparent", "Colour to composite over: a name, #rrggbb[aa], r,g,b[,a] or "
            "transparent."),
    Setting("renderer", str, "cpu", "Renderer stage: cpu (numpy reference) or gl (the GLSL shader, headless "
            "through OSMesa)."),
    Setting("outline_colour", str, None, "Draw the outline in this colour instead of the file's."),
    Setting("shadow", str, None, "Drop shadow under the sprite: offset and softness in texels (0,0,S,C: a glow).",
            metavar="DX,DY,SOFTNESS,COLOUR"),
    Setting("layout", str, None, "Draw from the textures of this layout (spec section 9.7); the image is the same.",
            choices=LAYOUTS),
)
