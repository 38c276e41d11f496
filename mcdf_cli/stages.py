"""Stage registry and the data types that flow between stages.

Conventions shared by all stages: arrays are row-major with y pointing down; pixel
(x, y) has its centre at (x + 0.5, y + 0.5); distances are Euclidean, between pixel
centres, in pixels of the array they are measured on; fields are linear data in [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from mcdf.errors import StageError

STAGE_KINDS = (
    "source",
    "flatten",
    "outline",
    "field_metric",
    "colouring",
    "regions",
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

    def signed_distance(self, mask: np.ndarray) -> np.ndarray:
        """Signed distance to the edge of ``mask`` (a union of labels), sub-pixel where possible."""
        from mcdf.distance import premultiplied, signed_distance, subpixel_signed_distance

        if self.source is None:
            return signed_distance(mask)
        if self.observed is None:
            self.observed = premultiplied(self.source).reshape(-1, 4)
        return subpixel_signed_distance(mask, self.observed, self.labels, premultiplied(self.palette))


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
        eq. 1-2), at least half a pixel.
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
    half_width: np.ndarray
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
