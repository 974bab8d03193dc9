"""Image files: PNG and JPEG through OpenCV, EXR (float data: depth, position maps) through OpenImageIO.

Inside the library images are H x W x C float32 in [0, 1] (EXR: float32 as stored). Channels are RGB order.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import OpenImageIO as oiio

from smplxlite.errors import SmplxliteError
from smplxlite.io.atomic import atomic_path

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_END = b"IEND\xaeB`\x82"
_JPEG_START, _JPEG_END = b"\xff\xd8", b"\xff\xd9"


class ImageFileError(SmplxliteError):
    """An image file is missing, unreadable, truncated or of the wrong size; the message names the file."""


def read_image(path: str | os.PathLike) -> np.ndarray:
    """Read an image; returns (H, W, C) float32: [0, 1] for PNG/JPEG (8 or 16 bit), stored values for EXR."""
    path = Path(path)
    if not path.is_file():
        raise ImageFileError(f"{path}: file not found")
    if path.suffix.lower() == ".exr":
        return _read_exr(path)
    check_image_complete(path)
    pixels = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if pixels is None:
        raise ImageFileError(f"{path}: not a readable image")
    scale = np.iinfo(pixels.dtype).max if np.issubdtype(pixels.dtype, np.integer) else 1.0
    image = pixels.astype(np.float32) / np.float32(scale)
    if image.ndim == 2:
        return image[:, :, None]
    if image.shape[2] == 3:
        return image[:, :, ::-1].copy()
    if image.shape[2] == 4:
        return image[:, :, [2, 1, 0, 3]].copy()
    return image


def write_image(
    path: str | os.PathLike, image: np.ndarray, bits: int = 8, channel_names: tuple[str, ...] | None = None
) -> None:
    """Write (H, W, C) or (H, W) image atomically. PNG/JPEG: values in [0, 1], `bits` 8 or 16 (PNG only);
    EXR: float32 values as they are (half precision is not used, depth needs the mantissa), the channels named
    `channel_names` (one name per channel; None: OpenImageIO's defaults, R, G, B, A)."""
    path = Path(path)
    image = np.asarray(image)
    if image.ndim == 2:
        image = image[:, :, None]
    if image.ndim != 3 or image.shape[2] not in (1, 2, 3, 4):
        raise ImageFileError(f"{path}: expected (H, W, C) with C in 1..4, got shape {image.shape}")
    if channel_names is not None and (path.suffix.lower() != ".exr" or len(channel_names) != image.shape[2]):
        raise ImageFileError(
            f"{path}: channel names {list(channel_names)} need an EXR file of {len(channel_names)} channels, "
            f"got {image.shape[2]} channels"
        )
    with atomic_path(path) as temporary:
        if path.suffix.lower() == ".exr":
            _write_exr(temporary, image.astype(np.float32), channel_names)
            return
        if bits not in (8, 16) or (bits == 16 and path.suffix.lower() != ".png"):
            raise ImageFileError(f"{path}: {bits}-bit output is not supported for {path.suffix}")
        dtype = np.uint8 if bits == 8 else np.uint16
        pixels = np.round(np.clip(image, 0.0, 1.0) * np.iinfo(dtype).max).astype(dtype)
        if pixels.shape[2] == 3:
            pixels = pixels[:, :, ::-1]
        elif pixels.shape[2] == 4:
            pixels = pixels[:, :, [2, 1, 0, 3]]
        if not cv2.imwrite(str(temporary), np.ascontiguousarray(pixels)):
            raise ImageFileError(f"{path}: OpenCV could not write the image")


def image_size(path: str | os.PathLike) -> tuple[int, int]:
    """(width, height) from the file header, without decoding the pixels."""
    path = Path(path)
    reader = oiio.ImageInput.open(str(path))
    if reader is None:
        raise ImageFileError(f"{path}: not a readable image ({_oiio_message(oiio.geterror)})")
    spec = reader.spec()
    reader.close()
    return spec.width, spec.height


def check_image_complete(path: str | os.PathLike) -> None:
    """Raise ImageFileError if a PNG or JPEG file is truncated (missing end marker), cheaply from its bytes."""
    path = Path(path)
    size = path.stat().st_size
    with path.open("rb") as handle:
        head = handle.read(8)
        handle.seek(max(0, size - 16))
        tail = handle.read()
    suffix = path.suffix.lower()
    if suffix == ".png":
        if not head.startswith(_PNG_SIGNATURE):
            raise ImageFileError(f"{path}: not a PNG file")
        if not tail.endswith(_PNG_END):
            raise ImageFileError(f"{path}: truncated PNG (no IEND chunk at the end)")
    elif suffix in (".jpg", ".jpeg"):
        if not head.startswith(_JPEG_START):
            raise ImageFileError(f"{path}: not a JPEG file")
        if _JPEG_END not in tail:
            raise ImageFileError(f"{path}: truncated JPEG (no end-of-image marker)")


def read_exr_channels(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The channels of an EXR file by name, each (H, W) float32 as stored."""
    path = Path(path)
    if not path.is_file():
        raise ImageFileError(f"{path}: file not found")
    names, pixels = _read_exr_named(path)
    return {name: np.ascontiguousarray(pixels[:, :, index]) for index, name in enumerate(names)}


def _read_exr(path: Path) -> np.ndarray:
    return _read_exr_named(path)[1]


def _read_exr_named(path: Path) -> tuple[list[str], np.ndarray]:
    reader = oiio.ImageInput.open(str(path))
    if reader is None:
        raise ImageFileError(f"{path}: not a readable EXR ({_oiio_message(oiio.geterror)})")
    try:  # OpenImageIO hands a damaged header's names to Python as they are, which may not decode
        names = list(reader.spec().channelnames)
        pixels = reader.read_image(format="float")
        error = _oiio_message(reader.geterror)
    except UnicodeDecodeError as decode_error:
        raise ImageFileError(f"{path}: damaged EXR header ({decode_error})") from decode_error
    finally:
        reader.close()
    if pixels is None or error:
        raise ImageFileError(f"{path}: cannot read EXR pixels ({error})")
    pixels = np.asarray(pixels, dtype=np.float32)
    return names, pixels[:, :, None] if pixels.ndim == 2 else pixels


def _oiio_message(geterror) -> str:
    """An OpenImageIO error message; one that quotes a damaged file's bytes may not decode as UTF-8."""
    try:
        return geterror()
    except UnicodeDecodeError:
        return "an error message that is not valid UTF-8"


def _write_exr(path: Path, image: np.ndarray, channel_names: tuple[str, ...] | None = None) -> None:
    # OpenImageIO 3.2 crashes on 2-D arrays: always pass H x W x C (docs/architecture.md).
    height, width, channels = image.shape
    writer = oiio.ImageOutput.create(str(path))
    if writer is None:
        raise ImageFileError(f"{path}: cannot create EXR writer ({oiio.geterror()})")
    spec = oiio.ImageSpec(width, height, channels, "float")
    if channel_names is not None:
        spec.channelnames = tuple(channel_names)
        if "Z" in channel_names:
            spec.z_channel = list(channel_names).index("Z")
    spec.attribute("compression", "zip")
    spec.attribute("DateTime", "")  # no write time in the header (OpenEXR's capDate): equal maps make equal files
    if not writer.open(str(path), spec) or not writer.write_image(np.ascontiguousarray(image)):
        error = writer.geterror()
        writer.close()
        raise ImageFileError(f"{path}: cannot write EXR ({error})")
    writer.close()
