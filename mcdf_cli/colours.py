"""Colours as users write them, and compositing straight-alpha RGBA over a background."""

from __future__ import annotations

import numpy as np

WHITE = (255, 255, 255, 255)
BLACK = (0, 0, 0, 255)


def parse_colour(text: str) -> tuple[int, int, int, int] | None:
    """'transparent', a CSS name, '#rgb[a]', '#rrggbb[aa]' or 'r,g,b[,a]' to RGBA (None for transparent).

    Raises
    ------
    ValueError
        One line that says what is wrong and shows the accepted forms.
    """
    from PIL import ImageColor  # here: the CLI parses colours before anything heavy is needed

    text = text.strip()
    if text.lower() in ("transparent", "none"):
        return None
    try:
        if "," in text:
            parts = [int(v) for v in text.split(",")]
            if len(parts) not in (3, 4) or not all(0 <= v <= 255 for v in parts):
                raise ValueError
            return tuple(parts + [255] * (4 - len(parts)))
        return tuple(int(v) for v in ImageColor.getcolor(text, "RGBA"))
    except ValueError:
        raise ValueError(f"{text!r} is not a colour (try white, #ff8800, 255,136,0 or transparent)") from None


def composite_over(rgba: np.ndarray, background=WHITE) -> np.ndarray:
    """Composite straight-alpha RGBA over an opaque ``background``: (H, W, 3) uint8, rounded.

    Parameters
    ----------
    rgba : (H, W, 4) ndarray of uint8
    background : (r, g, b[, a]) of int
        Only its RGB is used.
    """
    if rgba[..., 3].min() == 255:
        return np.ascontiguousarray(rgba[..., :3])
    a = rgba[..., 3:4].astype(np.float32) / 255.0
    bg = np.asarray(background[:3], np.float32)
    return np.clip(rgba[..., :3].astype(np.float32) * a + bg * (1.0 - a) + 0.5, 0, 255).astype(np.uint8)


def over_white(rgba: np.ndarray) -> np.ndarray:
    """:func:`composite_over` white, the paper's protocol."""
    return composite_over(rgba, WHITE)
