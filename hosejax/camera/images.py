r"""Reading camera frames: image files to float64 luminance arrays (thesis §5.2).

The thesis converts each colour photograph to grey scale, keeping the luminance: one value per pixel, the
brighter the pixel the higher the value (the black backdrop around 1-6, the light tube around 100 in
8-bit images). `read_image` does the same with MATLAB's `rgb2gray` weights,

$$
Y = 0.299\,R + 0.587\,G + 0.114\,B,
$$

in float64 and without rounding, in the file's own scale (8-bit files 0-255, 16-bit files 0-65535).
Grey images are returned as they are. Everything here runs on the host (Pillow and numpy); the
arithmetic on the frames is in `hosejax.camera.centreline`.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hosejax import limits
from hosejax.errors import UserError
from hosejax.progress import Progress

__all__ = [
    "CameraError",
    "IMAGE_SUFFIXES",
    "LUMA_WEIGHTS",
    "read_image",
    "list_frames",
    "read_frames",
]

#: File name endings (compared case-insensitively) that `list_frames` takes for frames.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff")

#: (R, G, B) weights of the luminance, as MATLAB's rgb2gray (ITU-R BT.601).
LUMA_WEIGHTS = (0.299, 0.587, 0.114)


class CameraError(UserError, ValueError):
    """Bad input to the camera pipeline: the message names the file or folder and says how to fix it."""


def _luminance(im) -> np.ndarray:
    """(H, W) float64 luminance of an opened Pillow image, in the file's own scale."""
    mode = im.mode
    if mode in ("L", "I", "F") or mode.startswith("I;16"):
        return np.asarray(im, dtype=np.float64)
    if mode == "1":
        return np.asarray(im.convert("L"), dtype=np.float64)  # 0 or 255
    if mode in ("LA", "La"):
        return np.asarray(im.getchannel(0), dtype=np.float64)  # grey + alpha: the grey
    if mode not in ("RGB", "RGBA", "RGBX", "RGBa"):
        im = im.convert("RGB")  # palette (P, PA), CMYK, YCbCr, LAB, HSV
    rgb = np.asarray(im, dtype=np.float64)[..., :3]
    wr, wg, wb = LUMA_WEIGHTS
    return wr * rgb[..., 0] + wg * rgb[..., 1] + wb * rgb[..., 2]


def read_image(path) -> np.ndarray:
    """One image file as an (H, W) float64 luminance array, in the file's own scale.

    Grey images (8-bit, 16-bit, 32-bit integer or float) come back as they are; colour images (RGB,
    RGBA, palette, ...) as $Y = 0.299 R + 0.587 G + 0.114 B$ (alpha is ignored). A multi-page TIFF gives
    its first page. Raises `CameraError`, naming the file, if it is missing, a folder, not an image
    Pillow can read, or larger than Pillow reads safely (a decompression bomb: more than
    `PIL.Image.MAX_IMAGE_PIXELS` pixels); `hosejax.limits.SizeError` if it is larger than memory.
    """
    import warnings

    from PIL import Image, UnidentifiedImageError

    p = Path(path)
    if not p.exists():
        raise CameraError(f"{p}: no such file; check the path")
    if p.is_dir():
        raise CameraError(f"{p}: is a folder, not an image file")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(p) as im:
                _check_size(p, im)
                im.load()
                return _luminance(im)
    except (Image.DecompressionBombError, Image.DecompressionBombWarning) as exc:
        raise CameraError(
            f"{p}: too large for a camera frame ({_bomb_pixels(exc)}; Pillow refuses images above "
            f"{Image.MAX_IMAGE_PIXELS:,} pixels as possible decompression bombs); crop or downscale "
            "the frames"
        ) from None
    except limits.SizeError:
        raise
    except UnidentifiedImageError:
        raise CameraError(
            f"{p}: not an image file that can be read (expected PNG, JPEG or TIFF); "
            "remove it or convert it"
        ) from None
    except (OSError, SyntaxError, ValueError) as exc:
        raise CameraError(
            f"{p}: could not read the image ({exc}); the file may be truncated or corrupt"
        ) from None


#: bytes per pixel while a frame is read: Pillow's copy (up to 4 bands of 8 bits, or 32-bit grey)
#: and the float64 luminance with one float64 temporary per colour band
PIXEL_BYTES = 4 + 8 * 4


def _check_size(p: Path, im) -> None:
    """Refuse (`hosejax.limits.SizeError`, naming the file) a frame larger than memory allows, from
    its header, before its pixels are decoded."""
    width, height = im.size
    limits.check_memory(
        f"{p} ({width}x{height} pixels)",
        float(width) * height * PIXEL_BYTES,
        "crop or downscale the frames",
    )


def _bomb_pixels(exc: Exception) -> str:
    """'900,000,000 pixels' from Pillow's message (or its message as it is)."""
    found = re.search(r"\((\d+) pixels\)", str(exc))
    return f"{int(found.group(1)):,} pixels" if found else str(exc).split(",")[0]


def _natural_key(path: Path):
    """Sort key that orders embedded numbers by value: frame2 < frame10 (then by the exact name)."""
    parts = re.split(r"(\d+)", path.name)
    return [int(t) if i % 2 else t.lower() for i, t in enumerate(parts)], path.name


def list_frames(folder) -> list[Path]:
    """The image files of a folder (suffixes in `IMAGE_SUFFIXES`), in natural name order.

    Natural order compares the numbers in the names by value, so `frame2.png` comes before
    `frame10.png`. Sub-folders and hidden files (names starting with ".", such as macOS "._" files) are
    skipped. Raises `CameraError` if the folder is missing, is not a folder, or holds no image files.
    """
    d = Path(folder)
    if not d.exists():
        raise CameraError(f"{d}: no such folder; check the path")
    if not d.is_dir():
        raise CameraError(f"{d}: is a file, not a folder of frames")
    files = [
        p
        for p in d.iterdir()
        if p.suffix.lower() in IMAGE_SUFFIXES and not p.name.startswith(".") and p.is_file()
    ]
    if not files:
        raise CameraError(
            f"no PNG, JPEG or TIFF files in {d}; put the frames there "
            f"(names ending in {', '.join(IMAGE_SUFFIXES)})"
        )
    return sorted(files, key=_natural_key)


def _size(shape: Sequence[int]) -> str:
    return f"{shape[1]}x{shape[0]} (width x height)"


def read_frames(folder) -> tuple[np.ndarray, list[Path]]:
    """All frames of a folder, in natural name order: `(frames (F, H, W) float64, paths)`.

    Raises `CameraError` if the folder has no images (see `list_frames`), a file cannot be read (see
    `read_image`), or the images are not all the same size (naming the first file that differs).
    """
    paths = list_frames(folder)
    first = read_image(paths[0])
    limits.check_memory(
        f"{len(paths):,} frames of {_size(first.shape)} in {Path(folder)}",
        float(len(paths)) * first.size * 8 * 2,  # the stack, and the centreline's copy of it
        "use fewer frames per trial (split the folder into several trials or runs), or crop them",
    )
    frames = np.empty((len(paths),) + first.shape, dtype=np.float64)
    frames[0] = first
    with Progress(len(paths), "frames", desc=f"read {Path(folder)}") as bar:
        bar.update(1)
        for i, p in enumerate(paths[1:], start=1):
            img = read_image(p)
            if img.shape != first.shape:
                raise CameraError(
                    f"{p}: image size {_size(img.shape)} differs from {_size(first.shape)} of "
                    f"{paths[0].name}; all frames of a camera must have the same size (crop them alike)"
                )
            frames[i] = img
            bar.update(1)
    return frames, paths
