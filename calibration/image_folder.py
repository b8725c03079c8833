"""Calibration views from a folder of image files (colour, 8-bit grey, 16-bit IR PNG,
float TIFF), converted to 8-bit grey at once to keep 30 HD views in little memory."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from calibration.errors import CalibrationError
from calibration.intrinsics import to_grey_u8

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff")


def image_files(directory: Path) -> list[Path]:
    """The image files directly in `directory`, sorted by name (hidden files skipped)."""
    directory = Path(directory)
    if not directory.is_dir():
        raise CalibrationError(f"{directory} is not a directory")
    files = sorted(
        p for p in directory.iterdir()
        if p.is_file() and not p.name.startswith(".") and p.suffix.lower() in IMAGE_SUFFIXES
    )
    if not files:
        raise CalibrationError(
            f"{directory} holds no image ({', '.join(IMAGE_SUFFIXES)} files)"
        )
    return files


def load_grey_images(directory: Path) -> tuple[list[Path], list[np.ndarray]]:
    """(files, 8-bit grey images) in the same order; a file that cannot be decoded is
    named in the error."""
    files = image_files(directory)
    images: list[np.ndarray] = []
    for path in files:
        try:
            data = np.fromfile(path, dtype=np.uint8)
        except OSError as exc:
            raise CalibrationError(f"cannot read {path}: {exc.strerror}") from None
        # imdecode rather than imread: no path-encoding trouble, no OpenCV log noise.
        image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
        if image is None:
            raise CalibrationError(f"{path} is not a readable image")
        images.append(to_grey_u8(image))
    return files, images
