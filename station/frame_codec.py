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


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_JPEG_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


def _declared_size(data: bytes) -> tuple[int, int] | None:
    """(height, width) a PNG or JPEG header declares, read before anything is decoded,
    so a header claiming a huge image is refused without allocating it."""
    if data.startswith(_PNG_SIGNATURE) and len(data) >= 24 and data[12:16] == b"IHDR":
        return int.from_bytes(data[20:24], "big"), int.from_bytes(data[16:20], "big")
    if data.startswith(b"\xff\xd8"):
        i = 2
        while i + 9 <= len(data):
            if data[i] != 0xFF:
                return None
            marker = data[i + 1]
            if marker == 0xFF:  # fill byte
                i += 1
                continue
            length = int.from_bytes(data[i + 2:i + 4], "big")
            if marker in _JPEG_SOF:
                return int.from_bytes(data[i + 5:i + 7], "big"), int.from_bytes(
                    data[i + 7:i + 9], "big")
            i += 2 + length
    return None


def _check_header(data: bytes, what: str, shape: tuple[int, ...]) -> None:
    declared = _declared_size(data)
    if declared is None:
        raise FrameDecodeError(f"{what} file is not a PNG/JPEG image with a readable header")
    if declared != shape[:2]:
        raise FrameDecodeError(
            f"{what} image header declares {declared[1]}x{declared[0]}, expected "
            f"{shape[1]}x{shape[0]}"
        )


def _decode(data: bytes, what: str, shape: tuple[int, ...], dtype: type) -> np.ndarray:
    _check_header(data, what, shape)
    try:
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    except cv2.error:
        image = None
    if image is None:
        raise FrameDecodeError(f"{what} file is not a readable image")
    if image.shape != shape or image.dtype != np.dtype(dtype):
        raise FrameDecodeError(f"{what} image is {image.shape} {image.dtype}, expected {shape}")
    return image


def decode_depth(data: bytes) -> np.ndarray:
    counts = _decode(data, "depth", (IR_HEIGHT, IR_WIDTH), np.uint16)
    return counts.astype(np.float32) / np.float32(DEPTH_COUNTS_PER_MM)  # float32 already


def decode_ir(data: bytes) -> np.ndarray:
    return _decode(data, "IR", (IR_HEIGHT, IR_WIDTH), np.uint16).astype(np.float32)


def check_ir(data: bytes) -> None:
    """The IR file's header (size) without decoding it: processing does not use IR, and
    its checksum already proves the bytes are the ones the station wrote."""
    _check_header(data, "IR", (IR_HEIGHT, IR_WIDTH))


def decode_color(data: bytes) -> np.ndarray:
    return _decode(data, "colour", (COLOR_HEIGHT, COLOR_WIDTH, 3), np.uint8)
