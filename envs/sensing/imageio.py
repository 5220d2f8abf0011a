"""Reading and writing frames as RGB arrays, with errors a user can act on."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ..files import atomic_write


def load_image(path: str | Path) -> np.ndarray:
    """Read an image file as (H, W, 3) uint8 RGB. Raises ValueError naming the file."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such image file")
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
