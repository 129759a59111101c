"""Bitmap slice stacks (PNG, TIFF, BMP, JPEG) -> Volume, ordered by an index file.

A folder holds one image per slice and, preferably, an index that says which file is
where: ``index.csv`` with columns ``file`` and ``z_mm`` (and optionally ``pixel_mm``), or
a plain list of file names in stack order (``index.txt``, ``*.lst``) with a slice spacing
given as an option. A sidecar ``geometry.json`` may give the pixel size ``dx_mm``,
``dy_mm``, the in-plane ``origin_mm``, a full ``affine``, ``slice_spacing_mm`` and a
``window_hu`` [lo, hi] that maps 16-bit values back to HU. World coordinates without an
affine are x = column * dx + x0, y = row * dy + y0, z = z_mm.
"""

from __future__ import annotations

import csv
import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from heartspline.errors import DependencyError, ReaderError
from heartspline.imaging.budget import check_budget
from heartspline.imaging.readers._common import (
    MAX_COORDINATE_MM,
    check_even_steps,
    check_spacing,
    field_numbers,
    head_bytes,
    natural_key,
    plain_files,
)
from heartspline.imaging.volume import Volume

__all__ = ["IMAGE_MAGIC", "read_bitmap", "sniff"]

IMAGE_MAGIC: dict[str, tuple[bytes, ...]] = {
    "png": (b"\x89PNG\r\n\x1a\n",),
    "tiff": (b"II*\x00", b"MM\x00*"),
    "bmp": (b"BM",),
    "jpeg": (b"\xff\xd8\xff",),
}
_LIST_NAMES = ("index.txt", "index.lst", "files.txt", "slices.txt")
_LUMA = np.array([0.2125, 0.7154, 0.0721])  # ITU-R BT.709, as skimage.color.rgb2gray


def _is_image(path: Path) -> bool:
    head = head_bytes(path, 8)
    return any(head.startswith(m) for ms in IMAGE_MAGIC.values() for m in ms)


def _index_csv(folder: Path) -> Path | None:
    p = folder / "index.csv"
    return p if p.is_file() else None


def _index_list(folder: Path) -> Path | None:
    for name in _LIST_NAMES:
        if (folder / name).is_file():
            return folder / name
    lists = sorted(folder.glob("*.lst"))
    return lists[0] if lists else None


def _csv_header(path: Path) -> list[str]:
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            return [c.strip().lower() for c in next(csv.reader(fh), [])]
    except (OSError, UnicodeDecodeError):
        return []


def sniff(path: str | Path) -> bool:
    """Tell whether ``path`` is a folder of images (or with an index) or an index CSV."""
    p = Path(path)
    if p.is_file():
        if p.suffix.lower() == ".csv":
            cols = _csv_header(p)
            return "file" in cols and "z_mm" in cols
        return False
    if not p.is_dir():
        return False
    if _index_csv(p) is not None or _index_list(p) is not None:
        return True
    return any(_is_image(f) for f in plain_files(p)[:16])


#: PNG modes that Pillow decodes to the array imageio gives (grey, 16-bit, RGB, RGBA),
#: with their channel count; other formats and modes go through imageio.
_PNG_MODES = {"L": 1, "I;16": 1, "I": 1, "F": 1, "RGB": 3, "RGBA": 4}


def _open_png(path: Path) -> Any:
    """The file as a lazy Pillow image when it is a one-frame PNG of a plain mode; else None.

    The header alone is read here; the pixels are decoded on ``np.asarray``. Pillow
    directly is 5-10 times faster than imageio's plugin layer for a stack of small slices.
    """
    if head_bytes(path, 8) != IMAGE_MAGIC["png"][0]:
        return None
    try:
        from PIL import Image

        with warnings.catch_warnings():  # Pillow's decompression-bomb warning: judged below
            warnings.simplefilter("ignore")
            img = Image.open(path)
    except Exception:  # an unreadable image is reported by _imread with its reason
        return None
    if img.mode not in _PNG_MODES or getattr(img, "n_frames", 1) != 1:
        img.close()
        return None
    return img


def _decode(path: Path) -> np.ndarray:
    img = _open_png(path)
    if img is not None:
        with img:
            return np.asarray(img)
    try:
        import imageio.v3 as iio
    except ImportError as exc:  # pragma: no cover - imageio comes with scikit-image
        raise DependencyError("reading bitmaps needs imageio: pip install imageio") from exc
    return np.asarray(iio.imread(path))


def _imread(path: Path) -> np.ndarray:
    try:
        img = _decode(path)
    except DependencyError:
        raise
    except Exception as exc:  # the plugins raise many types for a damaged image
        raise ReaderError(f"{path}: not a readable image ({exc}); expected PNG, TIFF, BMP "
                          "or JPEG") from exc
    if img.ndim == 3 and img.shape[-1] in (3, 4):
        img = img[..., :3].astype(np.float64) @ _LUMA
    elif img.ndim == 3 and img.shape[-1] == 1:
        img = img[..., 0]
    if img.ndim != 2:
        raise ReaderError(f"{path}: image has shape {img.shape}; expected one 2-D grey or RGB "
                          "slice per file")
    return img.astype(np.float32)


def _header_shape(path: Path) -> tuple[int, ...] | None:
    """Shape of an image from its header, without decoding; None if unknown."""
    img = _open_png(path)
    if img is not None:
        with img:
            w, h = img.size
            channels = _PNG_MODES[img.mode]
        return (h, w) if channels == 1 else (h, w, channels)
    try:
        import imageio.v3 as iio

        with warnings.catch_warnings():  # Pillow's decompression-bomb warning: judged below
            warnings.simplefilter("ignore")
            shape = iio.improps(path).shape
    except Exception:  # an unreadable image is reported by _imread with its reason
        return None
    return tuple(int(v) for v in shape) if len(shape) >= 2 else None


def _check_slice_headers(folder: Path, names: list[str]) -> None:
    """Every slice's size from its header, checked before any slice is decoded.

    The slices must agree, and the stack (float32, and its stacked copy) plus the
    decoding of one slice (float64 per channel for the grey conversion) must fit the
    memory budget; a slice whose header cannot be read is reported when it is decoded.
    """
    shapes = {n: sh for n in names if (sh := _header_shape(folder / n)) is not None}
    if not shapes:
        return
    sizes = [sh[:2] for sh in shapes.values()]
    common = max(set(sizes), key=sizes.count)
    odd = next((k for k, n in enumerate(names) if n in shapes and shapes[n][:2] != common),
               None)
    if odd is not None:
        h, w = shapes[names[odd]][:2]
        raise ReaderError(f"{folder}: slice {odd} ({names[odd]}) is {w}x{h} but the others are "
                          f"{common[1]}x{common[0]}; every slice of a stack needs the same size")
    channels = max(sh[2] if len(sh) > 2 else 1 for sh in shapes.values())
    check_budget((len(names), *common), np.float32,
                 f"{folder}: bitmap stack ({len(names)} slices, sizes from their headers)",
                 copies=round(2 + 2 * channels / len(names), 2))


def _read_index_csv(path: Path) -> tuple[list[str], np.ndarray, float | None]:
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            rows = [{k.strip().lower(): (v or "").strip() for k, v in r.items()
                     if k is not None} for r in csv.DictReader(fh)]  # None: extra cells
    except (UnicodeDecodeError, csv.Error) as exc:
        raise ReaderError(f"{path}: not a readable UTF-8 CSV ({exc}); expected an index with "
                          "the columns file, z_mm[, pixel_mm] and one slice per row") from None
    cols = _csv_header(path)
    if "file" not in cols or "z_mm" not in cols:
        raise ReaderError(f"{path}: an index CSV needs columns 'file' and 'z_mm'; found "
                          f"{cols}")
    if not rows:
        raise ReaderError(f"{path}: the index lists no slices")
    try:
        z = np.array([float(r["z_mm"]) for r in rows])
    except ValueError as exc:
        raise ReaderError(f"{path}: z_mm must be numbers ({exc})") from None
    if not np.all(np.isfinite(z)) or np.abs(z).max() > MAX_COORDINATE_MM:
        k = int(np.flatnonzero(~(np.abs(z) <= MAX_COORDINATE_MM))[0])
        raise ReaderError(f"{path}: z_mm of row {k + 1} is {z[k]:g}; expected finite slice "
                          f"positions within {MAX_COORDINATE_MM:g} mm")
    pixel = None
    if "pixel_mm" in cols:
        try:
            vals = {float(r["pixel_mm"]) for r in rows if r.get("pixel_mm")}
        except ValueError as exc:
            raise ReaderError(f"{path}: pixel_mm must be a number in mm ({exc})") from None
        if len(vals) > 1:
            raise ReaderError(f"{path}: pixel_mm differs between slices ({sorted(vals)}); "
                              "a stack needs one pixel size")
        pixel = vals.pop() if vals else None
    return [r["file"] for r in rows], z, pixel


def _read_list(path: Path) -> list[str]:
    try:
        lines = [ln.strip() for ln in path.read_text(encoding="utf-8").splitlines()]
    except UnicodeDecodeError as exc:
        raise ReaderError(f"{path}: not a readable UTF-8 file list ({exc}); expected one "
                          "slice file name per line") from None
    return [ln for ln in lines if ln and not ln.startswith("#")]


def _geometry(folder: Path) -> dict[str, Any]:
    """geometry.json, every value checked for type, shape, finiteness and range."""
    p = folder / "geometry.json"
    if not p.is_file():
        return {}
    try:
        g = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, RecursionError, json.JSONDecodeError) as exc:
        raise ReaderError(f"{p}: not valid JSON ({exc})") from None
    if not isinstance(g, dict):
        raise ReaderError(f"{p}: holds {type(g).__name__} {str(g)[:40]!r}; expected a JSON "
                          "object with dx_mm, dy_mm, origin_mm")
    where, out = str(p), dict(g)
    for key in ("dx_mm", "dy_mm", "slice_spacing_mm"):
        if key in g:
            out[key] = field_numbers(g[key], where, key, lo=0.0)[0]
            check_spacing([out[key]], where, key)
    if "origin_mm" in g:
        out["origin_mm"] = field_numbers(g["origin_mm"], where, "origin_mm", (2, 3),
                                         -MAX_COORDINATE_MM, MAX_COORDINATE_MM)
    if "window_hu" in g:
        lo, hi = field_numbers(g["window_hu"], where, "window_hu", 2, -1e6, 1e6)
        if not lo < hi:
            raise ReaderError(f"{p}: window_hu is {g['window_hu']!r}; expected [lo, hi] with "
                              "lo < hi (HU of the darkest and brightest stored value)")
        out["window_hu"] = [lo, hi]
    if "bits" in g:
        out["bits"] = int(field_numbers(g["bits"], where, "bits", lo=1, hi=32,
                                        integer=True)[0])
    if "affine" in g:
        rows = g["affine"]
        if not isinstance(rows, list) or len(rows) != 4:
            raise ReaderError(f"{p}: affine is {str(rows)[:60]!r}; expected a 4x4 matrix "
                              "(a list of 4 rows of 4 numbers)")
        aff = np.asarray([field_numbers(r, where, f"affine row {i}", 4)
                          for i, r in enumerate(rows)])
        if not np.allclose(aff[3], [0, 0, 0, 1]):
            raise ReaderError(f"{p}: affine's last row is {aff[3].tolist()}; expected "
                              "[0, 0, 0, 1]")
        check_spacing(np.linalg.norm(aff[:3, :3], axis=0), where, "affine")
        out["affine"] = aff
    if "frame" in g and not isinstance(g["frame"], str):
        raise ReaderError(f"{p}: frame is {g['frame']!r}; expected a name such as 'image'")
    return out


def _pixel_size(pixel_mm: float | tuple[float, float] | None, index_pixel: float | None,
                geom: dict[str, Any], folder: Path) -> tuple[float, float]:
    """(dy, dx) mm from the option, the index column or geometry.json, in that order."""
    if isinstance(pixel_mm, tuple):
        dy, dx = float(pixel_mm[0]), float(pixel_mm[1])
    elif pixel_mm is not None:
        dy = dx = float(pixel_mm)
    elif index_pixel is not None:
        dy = dx = index_pixel
    elif "dx_mm" in geom and "dy_mm" in geom:
        dy, dx = float(geom["dy_mm"]), float(geom["dx_mm"])
    else:
        raise ReaderError(f"{folder}: no pixel size; pass pixel_mm=, add a pixel_mm column to "
                          "index.csv or dx_mm/dy_mm to geometry.json")
    if not (dy > 0 and dx > 0 and np.isfinite(dy) and np.isfinite(dx)):
        raise ReaderError(f"{folder}: pixel size must be positive; got dy={dy}, dx={dx} mm")
    check_spacing([dy, dx], str(folder), "the pixel size")
    return dy, dx


def read_bitmap(path: str | Path, *, slice_spacing_mm: float | None = None,
                pixel_mm: float | tuple[float, float] | None = None) -> Volume:
    """Read a stack of 2-D images as one volume, in the order the index gives.

    Parameters
    ----------
    path : str or Path
        A folder of slices, or its ``index.csv``.
    slice_spacing_mm : float, optional
        Slice step for a plain file list or a folder without index (else taken from
        geometry.json ``slice_spacing_mm``). Ignored when index.csv gives ``z_mm``.
    pixel_mm : float or (dy, dx), optional
        Pixel size in mm; overrides index.csv and geometry.json.

    Returns
    -------
    Volume
        float32 ``data`` (z, y, x): grey values (RGB made grey by BT.709 luminance), or HU
        when geometry.json gives ``window_hu`` (value v of a B-bit image -> lo + v (hi -
        lo) / (2**B - 1)). Slice k is the k-th row of the index; without an index the
        files are in natural order ("img2" before "img10"), with a warning.

    Raises
    ------
    ReaderError
        A file named in the index is missing; slices of different sizes; duplicate,
        non-monotonic, zero or uneven z spacing (beyond 1e-3 relative); no pixel size or
        slice spacing; a geometry.json value of the wrong type, count or range.
    InputError
        The stack would exceed the memory budget (:mod:`heartspline.imaging.budget`):
        every slice's size is read from its header and checked before any is decoded.
    """
    p = Path(path)
    folder = p.parent if p.is_file() else p
    if not folder.is_dir():
        raise ReaderError(f"{p}: no such folder; expected a folder of image slices")
    geom = _geometry(folder)
    index_csv = p if p.is_file() else _index_csv(folder)
    index_pixel = None
    z: np.ndarray | None = None
    if index_csv is not None:
        names, z, index_pixel = _read_index_csv(index_csv)
        source = index_csv.name
    elif (lst := _index_list(folder)) is not None:
        names, source = _read_list(lst), lst.name
    else:
        names = [f.name for f in plain_files(folder) if _is_image(f)]
        if not names:
            raise ReaderError(f"{folder}: no image files (PNG, TIFF, BMP, JPEG) and no index")
        names.sort(key=natural_key)
        source = "natural order"
        warnings.warn(f"{folder}: no index.csv or file list; stacking {len(names)} images in "
                      "natural file-name order (img2 before img10); add index.csv (file, "
                      "z_mm) to fix the order and positions", stacklevel=2)
    missing = [n for n in names if not (folder / n).is_file()]
    if missing:
        raise ReaderError(f"{folder}: {len(missing)} file(s) named in {source} do not exist: "
                          f"{', '.join(missing[:5])}; fix the index or restore the files")
    if z is None:
        step = slice_spacing_mm if slice_spacing_mm is not None else geom.get(
            "slice_spacing_mm")
        if step is None:
            raise ReaderError(f"{folder}: {source} gives no slice positions; pass "
                              "slice_spacing_mm= or use an index.csv with a z_mm column")
        if not float(step) > 0:
            raise ReaderError(f"{folder}: slice spacing must be positive; got {step} mm "
                              "(zero spacing)")
        check_spacing([float(step)], str(folder), "the slice spacing")
        z = np.arange(len(names)) * float(step)
    if len(names) > 1:
        dz = check_even_steps(z, f"{folder}: z_mm in {source}", rtol=1e-3)
    else:
        dz = float(geom.get("slice_spacing_mm") or slice_spacing_mm or 1.0)
    dy, dx = _pixel_size(pixel_mm, index_pixel, geom, folder)
    _check_slice_headers(folder, names)
    slices = [_imread(folder / n) for n in names]
    shapes = [s.shape for s in slices]
    common = max(set(shapes), key=shapes.count)
    odd = next((k for k, s in enumerate(shapes) if s != common), None)
    if odd is not None:
        h, w = shapes[odd]
        raise ReaderError(f"{folder}: slice {odd} ({names[odd]}) is {w}x{h} but the others are "
                          f"{common[1]}x{common[0]}; every slice of a stack needs the same size")
    data = np.stack(slices)
    window = geom.get("window_hu")
    if window is not None:
        lo, hi = window
        full = float(2 ** geom.get("bits", 16) - 1)
        data = (np.float32(lo) + data * np.float32((hi - lo) / full)).astype(np.float32)
    if "affine" in geom:
        affine = geom["affine"]
        step_aff = float(np.linalg.norm(affine[:3, 2]))
        if abs(step_aff - abs(dz)) > 1e-3 * abs(dz):
            raise ReaderError(f"{folder}: geometry.json affine (slice step {step_aff:.4g} mm) "
                              f"disagrees with the index (step {abs(dz):.4g} mm)")
    else:
        origin = geom.get("origin_mm", [0.0, 0.0])[:2]
        affine = np.diag([dx, dy, dz, 1.0])
        affine[:3, 3] = [origin[0], origin[1], float(z[0])]
    meta: dict[str, Any] = {"source": str(p), "reader": "bitmap", "files": list(names),
                            "world_frame": str(geom.get("frame", "image")), "order": source}
    if window is not None:
        meta["window_hu"] = list(window)
    return Volume(data=data, affine=affine, meta=meta)
