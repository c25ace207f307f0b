"""8-bit greyscale PNG files: the container of every supported polar scan format."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from lookaround.core.errors import DataError
from lookaround.core.io import atomic_path

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# what Pillow raises on a corrupt file; a header claiming a huge image is a decompression bomb
_PIL_ERRORS = (
    OSError,
    SyntaxError,
    UnidentifiedImageError,
    ValueError,
    Image.DecompressionBombError,
)


def _check_signature(path: Path) -> None:
    try:
        with open(path, "rb") as f:
            head = f.read(len(PNG_SIGNATURE))
    except FileNotFoundError:
        raise DataError(f"scan file not found: {path}") from None
    if head != PNG_SIGNATURE:
        raise DataError(f"{path} is not a PNG file (bad signature)")


def png_size(path: str | os.PathLike) -> tuple[int, int]:
    """``(rows, columns)`` of a PNG, read from its header without decoding the pixels."""
    path = Path(path)
    _check_signature(path)
    try:
        with Image.open(path) as im:
            width, height = im.size
    except _PIL_ERRORS as error:
        raise DataError(f"{path} is not a readable PNG: {error}") from None
    return height, width


def read_gray_png(path: str | os.PathLike) -> np.ndarray:
    """Decode an 8-bit greyscale PNG into a ``(rows, columns)`` uint8 array.

    Raises DataError naming the file when it is missing, not a PNG, truncated or corrupt,
    or not 8-bit greyscale.
    """
    path = Path(path)
    _check_signature(path)
    try:
        with Image.open(path) as im:
            if im.mode != "L":
                raise DataError(f"{path}: expected an 8-bit greyscale PNG, got mode {im.mode}")
            im.load()
            return np.asarray(im)
    except _PIL_ERRORS as error:
        if isinstance(error, DataError):
            raise
        raise DataError(f"{path} is truncated or corrupt: {error}") from None


def write_gray_png(image: np.ndarray, path: str | os.PathLike, compress_level: int = 6) -> Path:
    """Write a ``(rows, columns)`` uint8 array as a greyscale PNG, atomically."""
    arr = np.asarray(image)
    if arr.ndim != 2 or arr.dtype != np.uint8:
        raise DataError(f"{path}: expected a 2-D uint8 image, got {arr.dtype} {arr.shape}")
    with atomic_path(path) as tmp:
        Image.fromarray(arr, mode="L").save(tmp, format="PNG", compress_level=compress_level)
    return Path(path)
