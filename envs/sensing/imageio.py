"""Reading and writing frames as RGB arrays, with errors a user can act on."""

from __future__ import annotations

import warnings
from pathlib import Path

import cv2
import numpy as np

from ..files import atomic_write

#: The most pixels an image read may have: 100 megapixels (10,000 x 10,000 px), 6 times the
#: largest frame the simulator renders (4096 x 4096). A larger one is refused from its header,
#: before anything is decoded: a 2.6 MB PNG can state 30,000 x 30,000 px, 2.7 GB decoded and
#: many times that in the ring's search.
MAX_PIXELS = 100_000_000


def image_size(path: str | Path) -> tuple[int, int]:
    """An image file's (width, height) as its header states them, decoding no pixel (Pillow
    reads the header and stops). ValueError naming the file when no known format's header is
    there (PNG, JPEG, BMP, TIFF, WebP, PNM ...) or it states more than :data:`MAX_PIXELS`."""
    from PIL import Image, UnidentifiedImageError

    limit = (f"more than the {MAX_PIXELS / 1e6:g} megapixels pipealign reads: scale it down "
             "(the simulator's frames are at most 4096 px a side)")
    try:
        with warnings.catch_warnings():  # Pillow's own bomb warning: the limit below is ours
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(path) as im:
                width, height = im.size
    except Image.DecompressionBombError:  # Pillow's limit is twice its 89 Mpx, above ours
        raise ValueError(f"{path}: the image has {limit}") from None
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError):
        raise ValueError(f"{path}: not a readable image (PNG, JPEG, BMP, TIFF ...)") from None
    if width * height > MAX_PIXELS:
        raise ValueError(f"{path}: {width} x {height} px is {limit}")
    return width, height


def load_image(path: str | Path) -> np.ndarray:
    """Read an image file as (H, W, 3) uint8 RGB. Raises ValueError naming the file, also for
    one over :data:`MAX_PIXELS` (refused from its header, before decoding)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such image file")
    image_size(path)
    data = np.fromfile(path, np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
    if image is None:
        raise ValueError(f"{path}: not a readable image (PNG, JPEG, BMP, TIFF ...)")
    return np.ascontiguousarray(image[:, :, ::-1])


def save_image(path: str | Path, rgb: np.ndarray) -> None:
    """Write an RGB frame atomically (temporary file, then rename); the format follows the suffix."""
    path = Path(path)
    ok, buf = cv2.imencode(path.suffix or ".png", np.ascontiguousarray(rgb[:, :, ::-1]))
    if not ok:
        raise ValueError(f"{path}: cannot encode an image with suffix {path.suffix!r}")
    atomic_write(path, buf.tobytes())
