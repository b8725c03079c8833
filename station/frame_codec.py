"""How frames are stored on disk (docs/session-format.md).

- depth: 16-bit PNG, 0.1 mm per count (4.5 m = 45000 counts), 0 = no data. The 0.05 mm
  rounding is 20x below the sensor's noise, so for processing it is lossless, and the
  file stays readable by any image tool.
- IR: 16-bit PNG, the sensor's 0-65535 range rounded to integers.
- colour: JPEG, quality 95. The Kinect's colour stream is JPEG-compressed by the device
  itself; PNG would cost ~6x the space (about 3-5 MB a frame) for no gain.
"""

from __future__ import annotations

import cv2
import numpy as np

from geometry.kinect_params import COLOR_HEIGHT, COLOR_WIDTH, IR_HEIGHT, IR_WIDTH

DEPTH_COUNTS_PER_MM = 10.0
JPEG_QUALITY = 95
PNG_COMPRESSION = 1  # fast; higher levels save ~10% for 3x the time


class FrameDecodeError(ValueError):
    """A stored frame file cannot be decoded or has the wrong shape."""


def encode_depth(depth_mm: np.ndarray) -> bytes:
    counts = np.clip(np.rint(depth_mm * DEPTH_COUNTS_PER_MM), 0, 65535).astype(np.uint16)
    return _encode(".png", counts, [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESSION])


def encode_ir(ir: np.ndarray) -> bytes:
    counts = np.clip(np.rint(ir), 0, 65535).astype(np.uint16)
    return _encode(".png", counts, [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESSION])


def encode_color(color_bgr: np.ndarray) -> bytes:
    return _encode(".jpg", color_bgr, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])


def _encode(ext: str, image: np.ndarray, params: list[int]) -> bytes:
    ok, buf = cv2.imencode(ext, image, params)
    if not ok:
        raise FrameDecodeError(f"OpenCV could not encode a {image.shape} {image.dtype} image")
    return buf.tobytes()


def _decode(data: bytes, what: str, shape: tuple[int, ...], dtype: type) -> np.ndarray:
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise FrameDecodeError(f"{what} file is not a readable image")
    if image.shape != shape or image.dtype != np.dtype(dtype):
        raise FrameDecodeError(f"{what} image is {image.shape} {image.dtype}, expected {shape}")
    return image


def decode_depth(data: bytes) -> np.ndarray:
    counts = _decode(data, "depth", (IR_HEIGHT, IR_WIDTH), np.uint16)
    return (counts.astype(np.float32) / np.float32(DEPTH_COUNTS_PER_MM)).astype(np.float32)


def decode_ir(data: bytes) -> np.ndarray:
    return _decode(data, "IR", (IR_HEIGHT, IR_WIDTH), np.uint16).astype(np.float32)


def decode_color(data: bytes) -> np.ndarray:
    return _decode(data, "colour", (COLOR_HEIGHT, COLOR_WIDTH, 3), np.uint8)
