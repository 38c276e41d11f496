"""Stage registry and the data types that flow between stages.

Conventions shared by all stages: arrays are row-major with y pointing down; pixel
(x, y) has its centre at (x + 0.5, y + 0.5); distances are Euclidean, between pixel
centres, in pixels of the array they are measured on; fields are linear data in [0, 1].
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Protocol

from mcdf.errors import StageError

if TYPE_CHECKING:  # numpy only for annotations: importing the stage contract stays cheap
    import numpy as np

    from mcdf.model import McdfImage

STAGE_KINDS = (  # the keys of PROTOCOLS, in pipeline order
    "source",
    "flatten",
    "outline",
    "field_metric",
    "colouring",
    "regions",
    "corners",
    "renderer",
    "quality_metric",
    "exporter",
)


@dataclass
class FlatImage:
    """Output of a ``flatten`` stage.

    Attributes
    ----------
    labels : (H, W) ndarray of int32
        Palette index of every pixel; every pixel has one.
    palette : (P, 4) ndarray of uint8
        sRGB colours with straight alpha; alpha 0 marks transparent background.
    source : (H, W, 4) ndarray of uint8, optional
        The antialiased input, from which later stages place edges with sub-pixel
        accuracy (:func:`mcdf.distance.subpixel_signed_distance`).
    """

    labels: np.ndarray
    palette: np.ndarray
    source: np.ndarray | None = None
    #: ``source`` premultiplied, float32, one row per pixel; computed on first use if None.
    observed: np.ndarray | None = field(default=None, repr=False)
    #: The source's measured compression noise (0 for clean art; see ``mcdf.plugins.flatten``).
    noise: float = 0.0
    #: Settings the stage chose for a noisy source (``merge_threshold``, ``min_region_area``, ...);
    #: the encoder takes ``min_region_area`` from it and reports them.
    settings: dict = field(default_factory=dict)

    def signed_distance(self, mask: np.ndarray, *, limit: float | None = None, **options) -> np.ndarray:
        """Signed distance to the edge of ``mask`` (a union of labels), sub-pixel where possible.

        With ``limit``, distances beyond ``limit`` pixels may come back as ``FAR`` (see
        :func:`mcdf.distance.subpixel_signed_distance`), for fields that saturate there;
        ``options`` go to that function too (``tangent=``, ...) when there is a source.
        """
        from mcdf.distance import premultiplied, signed_distance, subpixel_signed_distance

        if self.source is None:
            return signed_distance(mask)
        if self.observed is None:
            self.observed = premultiplied(self.source).reshape(-1, 4)
        return subpixel_signed_distance(mask, self.observed, self.labels, premultiplied(self.palette), limit=limit,
                                        **options)


class _ComputedOnFirstRead:
    """A dataclass field that may be set to a function of no arguments: called on the first read, its value kept."""

    def __set_name__(self, owner, name):
        self.slot = "_" + name

    def __get__(self, instance, owner=None):
        if instance is None:  # the dataclass asks for a default: there is none
            raise AttributeError(self.slot[1:])
        value = instance.__dict__[self.slot]
        if callable(value):
            value = instance.__dict__[self.slot] = value()
        return value

    def __set__(self, instance, value):
        instance.__dict__[self.slot] = value


@dataclass
class Outline:
    """Output of an ``outline`` stage.

    Attributes
    ----------
    mask : (H, W) ndarray of bool
        Outline (dark stroke) pixels.
    skeleton : (H, W) ndarray of bool
        Zhang-Suen skeleton of ``mask``.
    signed_distance : (H, W) ndarray of float32
        Signed distance to the outline's edge, positive inside, sub-pixel accurate.
    half_width : (H, W) ndarray of float32
        Half thickness of the line at the skeleton pixel nearest to each pixel (w in
        eq. 1-2), at least half a pixel. A stage may give a function of no arguments
        instead: it is called on the first read (once), so that an encode whose field
        metric never reads the widths does not pay for them.
    colour : tuple of 4 ints
        Outline colour, sRGB with straight alpha: the main one (the most common outline
        colour) when the outline has several. Readers of format 1.0, which store a single
        outline colour, draw every outline in it.
    regions : FlatImage
        The input with outline pixels given to the nearest non-outline colour, so that
        colour regions meet beneath the outline (paper, Fig. 4).
    colour_labels : (H, W) ndarray of int, or None
        The colour of each outline pixel, as an index into ``regions.palette`` (-1 off
        the mask; only the values on ``mask`` are read). The encoder turns several
        outline colours into LUT entries and the ``outline_indices`` channel. None (the
        default, for outline stages written before outlines had several colours) means
        every outline pixel is ``colour``.
    """

    mask: np.ndarray
    skeleton: np.ndarray
    signed_distance: np.ndarray
    half_width: np.ndarray = _ComputedOnFirstRead()
    colour: tuple[int, int, int, int]
    regions: FlatImage
    colour_labels: np.ndarray | None = None


@dataclass
class Colouring:
    """Output of a ``colouring`` stage.

    Attributes
    ----------
    ids : (R,) ndarray of uint8
        Region ID in 1..4 of each region.
    conflicts : list of (int, int, int)
        Pairs of regions ``(a, b, weight)`` of different colours that had to share an ID
        (the documented fallback); empty when the colouring is valid. ``weight`` counts
        the pixel pairs within reach of each other.
    method : str
        How the IDs were found (for reports).
    """

    ids: np.ndarray
    conflicts: list = field(default_factory=list)
    method: str = ""


# --------------------------------------------------------------------------- the contract of each kind
#
# One Protocol per stage kind: its ``__call__`` is the call mcdf makes. Parameters without a
# default are always passed; those with one are passed when the user gives them (a stage may
# leave those out, or take ``**kwargs``). Registration checks a function against its kind's
# Protocol (:func:`check_signature`), so a stage that could never be called fails when its
# plugin loads, naming the plugin, not halfway through a batch.


class SourceStage(Protocol):
    def __call__(self, path, *, target_size: int | None, max_pixels: int = ..., frame: int = ...) -> np.ndarray: ...


class FlattenStage(Protocol):
    def __call__(self, rgba: np.ndarray, **params) -> FlatImage: ...


class OutlineStage(Protocol):
    def __call__(self, flat: FlatImage, **params) -> Outline: ...


class FieldMetricStage(Protocol):
    def __call__(self, outline: Outline, *, spread: float, base: float, rate: float) -> np.ndarray: ...


class ColouringStage(Protocol):
    def __call__(self, regions: np.ndarray, region_colours: np.ndarray, *, reach: float) -> Colouring: ...


class RegionsStage(Protocol):
    def __call__(self, layer: FlatImage, regions: np.ndarray, region_ids: np.ndarray,
                 region_lut_index: np.ndarray, *, spread: float, size: tuple[int, int]) -> tuple: ...


class CornersStage(Protocol):
    # outline, outline_field: the Outline and the quantised RelSDF 3 samples, passed only to a stage
    # that takes them (for the strokes' corners, spec #chunk-scrn); it may lower saturated samples in place
    def __call__(self, layer: FlatImage, slot_map: np.ndarray, fields: np.ndarray, *, spread: float,
                 outline: Outline | None = ..., outline_field: np.ndarray | None = ...) -> np.ndarray | None: ...


class RendererStage(Protocol):
    def __call__(self, image: McdfImage, *, width: int, height: int, cutoff: float | None,
                 background: tuple | None, outline_colour=..., shadow=..., palette=..., layout=...) -> np.ndarray: ...


class QualityMetricStage(Protocol):
    def __call__(self, reference: np.ndarray, test: np.ndarray) -> float: ...


class ExporterStage(Protocol):
    def __call__(self, image: McdfImage, path, *, layout: str | None) -> None: ...


#: Stage kind -> the Protocol its functions follow.
PROTOCOLS: dict[str, type] = {
    "source": SourceStage,
    "flatten": FlattenStage,
    "outline": OutlineStage,
    "field_metric": FieldMetricStage,
    "colouring": ColouringStage,
    "regions": RegionsStage,
    "corners": CornersStage,
    "renderer": RendererStage,
    "quality_metric": QualityMetricStage,
    "exporter": ExporterStage,
}


def takes_keyword(function: Callable, name: str) -> bool:
    """Whether ``function`` (a :class:`Stage`, or a plain callable) accepts the keyword argument
    ``name``: a parameter of that name, or ``**kwargs``. False where its signature cannot be read.

    For the arguments mcdf passes only to a stage that takes them (a renderer's effects, a
    source's ``data``, the corners stage's ``outline``).
    """
    try:
        parameters = inspect.signature(getattr(function, "function", function)).parameters
    except (TypeError, ValueError):
        return False
    return name in parameters or any(p.kind is p.VAR_KEYWORD for p in parameters.values())


def check_signature(kind: str, function: Callable) -> str | None:
    """Why ``function`` cannot be called as a ``kind`` stage, or None when it can.

    The arguments mcdf always passes (the Protocol's parameters without a default) must
    bind; the optional ones need not be accepted. A function whose signature cannot be read
    (some builtins) is accepted.
    """
    try:
        signature = inspect.signature(function)
    except (TypeError, ValueError):
        return None
    wanted = list(inspect.signature(PROTOCOLS[kind].__call__).parameters.values())[1:]  # drop self
    args, kwargs = [], {}
    for p in wanted:
        if p.kind is p.VAR_KEYWORD or p.default is not p.empty:
            continue
        if p.kind is p.KEYWORD_ONLY:
            kwargs[p.name] = None
        else:
            args.append(None)
    try:
        signature.bind(*args, **kwargs)
    except TypeError as exc:
        call = ", ".join(["arg"] * len(args) + [f"{k}=" for k in kwargs])
        return f"cannot be called as mcdf calls a {kind} stage, f({call}): {exc}"
    return None


@dataclass(frozen=True)
class Stage:
    """A registered stage."""

    kind: str
    name: str
    function: Callable
    plugin: str
    description: str = ""
    attributes: dict = field(default_factory=dict)

    def __call__(self, *args, **kwargs):
        return self.function(*args, **kwargs)


class StageRegistry:
    """All stages registered by the loaded plugins, by kind and name."""

    def __init__(self):
        self._stages: dict[str, dict[str, Stage]] = {kind: {} for kind in STAGE_KINDS}

    def register_from(self, plugin: str) -> Callable[..., None]:
        """Return the ``register`` callable handed to one plugin's ``mcdf_register_stages``."""

        def register(kind: str, name: str, function: Callable, *, description: str = "", **attributes: Any):
            if kind not in self._stages:
                raise StageError(f"plugin {plugin!r} registers unknown stage kind {kind!r}; kinds: {', '.join(STAGE_KINDS)}")
            if not callable(function):
                raise StageError(f"plugin {plugin!r} registers {kind} stage {name!r} with a non-callable")
            problem = check_signature(kind, function)
            if problem:
                raise StageError(f"plugin {plugin!r} registers {kind} stage {name!r} that {problem}")
            if name in self._stages[kind]:
                other = self._stages[kind][name].plugin
                raise StageError(f"{kind} stage {name!r} registered twice: by plugin {other!r} and by {plugin!r}")
            doc = description or (function.__doc__ or "").strip().split("\n")[0]
            self._stages[kind][name] = Stage(kind, name, function, plugin, doc, dict(attributes))

        return register

    def get(self, kind: str, name: str) -> Stage:
        """The stage ``name`` of ``kind``; StageError listing the choices if there is none."""
        try:
            return self._stages[kind][name]
        except KeyError:
            known = ", ".join(sorted(self._stages.get(kind, {}))) or "none"
            raise StageError(f"no {kind} stage named {name!r} (available: {known})") from None

    def names(self, kind: str) -> list[str]:
        return sorted(self._stages[kind])

    def all(self) -> list[Stage]:
        return [s for kind in STAGE_KINDS for _, s in sorted(self._stages[kind].items())]
