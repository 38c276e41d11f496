"""The in-memory form of a ``.mcdf`` file.

:class:`McdfImage` holds exactly what the container stores (spec ``#chunk-chan``):
channels keep their quantised sample type, so what the encoder returns, what is
written and what a reader returns render identically.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Literal

import numpy as np

from mcdf.options import OUTLINE_METRICS as _OUTLINE_METRICS

OutlineMetric = Literal["none", "df", "sdf", "relsdf", "relsdf2", "relsdf3"]
OUTLINE_METRICS: tuple[OutlineMetric, ...] = _OUTLINE_METRICS

#: RelSDF 2 (outline metric 4) stores (f / w)^2 / R^2 with this R: f / w up to 4, so every cutoff
#: down to 0.5 - log_b(4) / r (0.3 with b = 2, r = 10) draws its line (spec #field-values).
RELSDF2_RANGE = 3.0

#: RelSDF 3 (outline metric 5) stores f / w linearly, clamp(f / (w R)), with this R: the renderer
#: squares each tap before the bicubic weights, so straight lines are still exact, and taps two
#: texels from a line one texel wide (f / w = 5) are not clamped (spec #field-values).
RELSDF3_RANGE = 5.0

#: Number of region IDs (and so RegSDF field channels and index channels).
N_REGION_IDS = 4


@dataclass(frozen=True)
class RenderParameters:
    """Everything a renderer needs besides the channels (spec ``#chunk-parm``).

    Distances are in texels of the field textures.
    """

    outline_metric: OutlineMetric = "relsdf"
    relsdf_base: float = 2.0  # b in eq. 1-2
    relsdf_rate: float = 10.0  # r in eq. 1-2
    outline_spread: float = 4.0  # DF/SDF: texels from the 0.5 level to 0 (or 1)
    region_spread: float = 4.0  # RegSDF: texels from the 0.5 level to 0 (or 1)
    cutoff: float = 0.5  # default outline cutoff
    outline_colour: tuple[int, int, int, int] = (0, 0, 0, 255)  # sRGB, straight alpha

    def __post_init__(self):
        # The file stores these as IEEE 754 binary32: keep exactly what a reader will get back.
        for name in ("relsdf_base", "relsdf_rate", "outline_spread", "region_spread", "cutoff"):
            value = getattr(self, name)
            with np.errstate(over="ignore"):
                stored = float(np.float32(value))
            # 1e308 passes "> 0" but is inf in binary32: a file no reader accepts. Refuse it here.
            if not np.isfinite(stored):
                raise ValueError(f"{name} must be a finite number that binary32 holds (|x| < 3.4e38), got {value!r}")
            object.__setattr__(self, name, stored)
        object.__setattr__(self, "outline_colour", tuple(int(c) for c in self.outline_colour))
        if self.outline_metric not in OUTLINE_METRICS:
            raise ValueError(f"outline_metric must be one of {OUTLINE_METRICS}, got {self.outline_metric!r}")
        if not self.relsdf_base > 1.0:
            raise ValueError(f"relsdf_base (b) must be > 1, got {self.relsdf_base}")
        if not self.relsdf_rate > 0.0:
            raise ValueError(f"relsdf_rate (r) must be > 0, got {self.relsdf_rate}")
        for name in ("outline_spread", "region_spread"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if not 0.0 <= self.cutoff <= 1.0:
            raise ValueError(f"cutoff must lie in [0, 1], got {self.cutoff}")

    def to_dict(self) -> dict:
        """JSON-ready form (``mcdf inspect --json``, conformance vector facts)."""
        return {**asdict(self), "outline_colour": list(self.outline_colour)}


#: Most frames a frame table holds (spec ``#chunk-frms``).
MAX_FRAMES = 4096
#: Most bytes of a frame's name, UTF-8 encoded.
MAX_FRAME_NAME_BYTES = 255


@dataclass(frozen=True)
class Frame:
    """One sprite of a sheet: a rectangle of the fields (spec ``#chunk-frms``).

    Attributes
    ----------
    name : str
        Unique within the sheet, 1 to 255 bytes of UTF-8 without control characters.
    x, y, width, height : int
        The rectangle in texels: columns ``x .. x + width - 1``, rows ``y .. y + height - 1``.
    source_width, source_height : int
        The size of the image this frame was encoded from (0, 0 when unknown): its render size.
    cutoff : float
        The frame's own default outline cutoff (the sheet's ``params.cutoff`` is one for all).
    """

    name: str
    x: int
    y: int
    width: int
    height: int
    source_width: int = 0
    source_height: int = 0
    cutoff: float = 0.5

    def __post_init__(self):
        for name in ("x", "y", "width", "height", "source_width", "source_height"):
            object.__setattr__(self, name, int(getattr(self, name)))
        object.__setattr__(self, "cutoff", float(np.float32(self.cutoff)))  # stored as binary32

    def to_dict(self) -> dict:
        """JSON-ready form (``mcdf inspect --json``, ``mcdf.json``)."""
        return asdict(self)

    def problem(self) -> str | None:
        """Why this frame cannot be stored (name, sizes, cutoff), or None."""
        if not isinstance(self.name, str) or not self.name:
            return "a frame name must be a non-empty string"
        try:
            raw = self.name.encode("utf-8")
        except UnicodeEncodeError:
            return f"frame name {self.name!r} is not text (a lone surrogate)"
        if len(raw) > MAX_FRAME_NAME_BYTES:
            return f"frame name {self.name[:20]!r}... is longer than {MAX_FRAME_NAME_BYTES} bytes of UTF-8"
        if any(ord(c) < 0x20 or ord(c) == 0x7F for c in self.name):
            return f"frame name {self.name!r} holds a control character"
        if self.x < 0 or self.y < 0 or self.width < 1 or self.height < 1:
            return f"frame {self.name!r}: impossible rectangle {self.width}x{self.height} at ({self.x}, {self.y})"
        if (self.source_width == 0) != (self.source_height == 0) or min(self.source_width, self.source_height) < 0:
            return f"frame {self.name!r}: source size {self.source_width}x{self.source_height} must be both 0 or both positive"
        if not (np.isfinite(self.cutoff) and 0.0 <= self.cutoff <= 1.0):
            return f"frame {self.name!r}: cutoff {self.cutoff} is not in [0, 1]"
        return None


def frame_table_problem(frames, width: int, height: int, padding: int) -> str | None:
    """Why ``frames`` (with ``padding`` texels around each) is not a valid table for a ``width`` x ``height`` field.

    Every frame must be valid, lie inside the field, have a unique name, and its rectangle
    grown by ``padding`` (clipped to the field) must not overlap another's grown rectangle.
    """
    if not 1 <= len(frames) <= MAX_FRAMES:
        return f"a frame table holds 1 to {MAX_FRAMES} frames, got {len(frames)}"
    if not 0 <= padding <= 0xFFFF:
        return f"frame padding must be 0..65535 texels, got {padding}"
    seen = set()
    for f in frames:
        why = f.problem()
        if why:
            return why
        if f.x + f.width > width or f.y + f.height > height:
            return f"frame {f.name!r} ({f.width}x{f.height} at ({f.x}, {f.y})) lies outside the {width}x{height} field"
        if f.name in seen:
            return f"two frames are named {f.name!r}"
        seen.add(f.name)
    r = np.array([(f.x, f.y, f.x + f.width, f.y + f.height) for f in frames], np.int64)
    r[:, :2] = np.maximum(r[:, :2] - padding, 0)
    r[:, 2] = np.minimum(r[:, 2] + padding, width)
    r[:, 3] = np.minimum(r[:, 3] + padding, height)
    # pairwise overlap of the grown rectangles, in blocks so that 4096 frames stay small
    for start in range(0, len(r), 512):
        a = r[start:start + 512, None, :]
        hit = (a[..., 0] < r[None, :, 2]) & (r[None, :, 0] < a[..., 2]) & (a[..., 1] < r[None, :, 3]) & (r[None, :, 1] < a[..., 3])
        hit[np.arange(len(a)), np.arange(start, start + len(a))] = False
        if hit.any():
            i, j = np.argwhere(hit)[0]
            return (f"frames {frames[start + i].name!r} and {frames[j].name!r} overlap"
                    + (f" (each with its padding of {padding} texels)" if padding else ""))
    return None


@dataclass
class McdfImage:
    """A multi-colour distance field image.

    Attributes
    ----------
    outline : (H, W) ndarray of uint8 or uint16, or None
        The outline field (RelSDF, SDF or DF, per ``params.outline_metric``);
        None when the metric is ``"none"``. Unsigned normalised samples.
    region_fields : (4, H, W) ndarray of uint8 or uint16
        RegSDF: one signed distance field per region ID 1-4, 0.5 on region boundaries.
    region_indices : (4, H, W) ndarray of uint8
        For each region ID, the LUT index of the nearest region with that ID (where that ID's
        field is 0 all round a texel, of one near it: spec § 8.4.6).
    lut : (N, 4) ndarray of uint8
        Colour look-up table, sRGB with straight alpha; 1 <= N <= 256.
    params : RenderParameters
    outline_indices : (H, W) ndarray of uint8, or None
        Outline colours (spec ``#chunk-oidx``): at each texel, the LUT index of the colour of
        the nearest outline stroke. None draws every outline in ``params.outline_colour``.
    source_size : (width, height) of the image the fields were computed from.
    info : dict
        Free metadata (JSON-serialisable), stored in the ancillary ``iNFO`` chunk.
    frames : list of Frame
        A sprite sheet's frame table (the ancillary ``fRMS`` chunk); empty for one sprite.
    frame_padding : int
        Texels around each frame that repeat its edge texels (``mcdf atlas`` writes them).
    corners : (2, H, W) ndarray of uint8, or None
        Corner channels (spec ``#chunk-crnr``, the ancillary ``cRNR`` chunk): pseudo-distances
        to the two edges of the nearest sharp corner of a region boundary, 255 and 0 (neutral)
        away from corners. None draws every corner as the region fields round it.
    """

    region_fields: np.ndarray
    region_indices: np.ndarray
    lut: np.ndarray
    params: RenderParameters = field(default_factory=RenderParameters)
    outline: np.ndarray | None = None
    outline_indices: np.ndarray | None = None
    source_size: tuple[int, int] = (0, 0)
    info: dict = field(default_factory=dict)
    frames: list[Frame] = field(default_factory=list)
    frame_padding: int = 0
    corners: np.ndarray | None = None

    def frame(self, name: str) -> Frame:
        """The frame called ``name``; ValueError with a one-line reason when there is none."""
        for f in self.frames:
            if f.name == name:
                return f
        if not self.frames:
            raise ValueError("has no frames (only a sprite sheet made by 'mcdf atlas' has a frame table)")
        names = ", ".join(repr(f.name) for f in self.frames[:8]) + (", ..." if len(self.frames) > 8 else "")
        raise ValueError(f"has no frame named {name!r} (its {len(self.frames)} frames: {names})")

    @property
    def width(self) -> int:
        return int(self.region_fields.shape[2])

    @property
    def height(self) -> int:
        return int(self.region_fields.shape[1])

    def validate(self) -> None:
        """Raise ValueError if the arrays are inconsistent with each other or the params."""
        h, w = self.height, self.width
        if self.region_fields.shape != (N_REGION_IDS, h, w):
            raise ValueError(f"region_fields must have shape (4, H, W), got {self.region_fields.shape}")
        if self.region_fields.dtype not in (np.uint8, np.uint16):
            raise ValueError(f"region_fields must be uint8 or uint16, got {self.region_fields.dtype}")
        if self.region_indices.shape != (N_REGION_IDS, h, w) or self.region_indices.dtype != np.uint8:
            raise ValueError("region_indices must be a uint8 array of shape (4, H, W)")
        if self.lut.ndim != 2 or self.lut.shape[1] != 4 or self.lut.dtype != np.uint8:
            raise ValueError(f"lut must be a uint8 array of shape (N, 4), got {self.lut.dtype} {self.lut.shape}")
        if not 1 <= len(self.lut) <= 256:
            raise ValueError(f"lut must have 1 to 256 entries, got {len(self.lut)}")
        if int(self.region_indices.max(initial=0)) >= len(self.lut):
            raise ValueError("region_indices refer past the end of the LUT")
        if (self.params.outline_metric == "none") != (self.outline is None):
            raise ValueError("outline must be present exactly when outline_metric is not 'none'")
        if self.outline is not None:
            if self.outline.shape != (h, w) or self.outline.dtype not in (np.uint8, np.uint16):
                raise ValueError("outline must be a uint8 or uint16 array of shape (H, W)")
        if self.outline_indices is not None:
            if self.outline is None:
                raise ValueError("outline_indices need an outline")
            if self.outline_indices.shape != (h, w) or self.outline_indices.dtype != np.uint8:
                raise ValueError("outline_indices must be a uint8 array of shape (H, W)")
            if int(self.outline_indices.max(initial=0)) >= len(self.lut):
                raise ValueError("outline_indices refer past the end of the LUT")
        if self.corners is not None and (self.corners.shape != (2, h, w) or self.corners.dtype != np.uint8):
            raise ValueError("corners must be a uint8 array of shape (2, H, W)")
        if self.frames:
            why = frame_table_problem(self.frames, w, h, self.frame_padding)
            if why:
                raise ValueError(why)

    def outline_colours(self) -> np.ndarray:
        """The LUT indices of the outline colours in use (empty without outline_indices)."""
        if self.outline_indices is None:
            return np.zeros(0, np.int64)
        return np.flatnonzero(np.bincount(self.outline_indices.ravel(), minlength=len(self.lut)))

    def nbytes(self) -> int:
        """Bytes the channels and LUT occupy in memory, uncompressed."""
        arrays = [self.region_fields, self.region_indices, self.lut]
        arrays += [a for a in (self.outline, self.outline_indices, self.corners) if a is not None]
        return sum(a.nbytes for a in arrays)
