"""Triangle meshes of a model for ParaView, 3D Slicer, MeshLab and printers.

STL (binary), PLY (binary) and OBJ go through trimesh; VTP (VTK XML PolyData, what
ParaView and 3D Slicer open natively) through pyevtk's ``VtkFile`` (meshio 5.3 has no
PolyData writer); VTU (VTK XML UnstructuredGrid, which both also open) through meshio.
No format is written by hand here. The writer is picked from :data:`MESH_WRITERS` by
the file extension (or ``format=``); every file is written to a temporary name and
renamed into place. STL (by definition) and PLY (trimesh's choice) store coordinates as
float32, about 1e-5 mm at 100 mm; OBJ keeps 8 decimals, VTP and VTU float64.

A closed model's mesh (:meth:`heartspline.models.ModelBase.mesh`) is watertight: the
apex is one pole vertex, the base ring is closed by a fan around its centroid, and every
face is oriented outward (positive signed volume).

Meshes from other tools are *read* as surface points (:func:`read_mesh`): STL, OBJ and
PLY through trimesh, legacy VTK through meshio, and VTK XML PolyData (VTP, which meshio
does not read) by the small reader here (its ``Points`` array only; ASCII, base64 or
appended raw data, uncompressed or zlib), so a mesh is fitted like a point cloud.

Before a mesh is parsed, the size it declares is checked against the memory budget
(:func:`~heartspline.imaging.budget.check_budget`, :data:`_MESH_COPIES` float64 copies of
the vertices: the library's array, ours and the sorted copy that drops repeated vertices):
a binary STL by the triangle count in its header (three vertices each; a file shorter than
that count needs is refused as truncated), a VTP by the ``NumberOfPoints`` of its pieces,
a legacy VTK by its ``POINTS`` (or ``DIMENSIONS``) line, a PLY by its ``element`` lines;
a text STL or an OBJ declares nothing, and its size bounds its vertex count (a vertex line
``v 0 0 0`` is at least 8 bytes, ``vertex 0 0 0`` 13).
"""

from __future__ import annotations

import base64
import contextlib
import io
import os
import re
import xml.etree.ElementTree as ET
import zlib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeAlias

import numpy as np
from numpy.typing import ArrayLike

from heartspline._atomic import atomic_open, atomic_path
from heartspline._typing import FloatArray, IntArray
from heartspline.errors import InputError, ReaderError
from heartspline.imaging.budget import check_budget
from heartspline.imaging.readers._common import check_coordinates, head_bytes
from heartspline.io.pointcloud import check_ply_budget
from heartspline.models import SurfaceModel

__all__ = ["MESH_READ_SUFFIXES", "MESH_WRITERS", "Scalars", "as_mesh", "read_mesh",
           "sniff_mesh", "write_mesh"]

#: Per-vertex values: an array of shape (V,), or a function of the vertices
#: (V, 3) world mm returning one, keyed by the name the array gets in the file.
Scalars: TypeAlias = Mapping[str, "ArrayLike | Callable[[FloatArray], ArrayLike]"]

_PointData: TypeAlias = dict[str, FloatArray]
_Writer: TypeAlias = Callable[[FloatArray, IntArray, _PointData, Path], None]


def _trimesh(vertices: FloatArray, faces: IntArray) -> Any:
    import trimesh

    return trimesh.Trimesh(vertices, faces, process=False, validate=False)


def _no_point_data(fmt: str, point_data: _PointData) -> None:
    if point_data:
        raise InputError(f"{fmt.upper()} files cannot hold per-vertex values "
                         f"({sorted(point_data)}); write .ply or .vtp to keep them")


_STL_RECORD = np.dtype([("normal", "<f4", (3,)), ("vertices", "<f4", (3, 3)),
                        ("attribute", "<u2")])


def _write_stl(vertices: FloatArray, faces: IntArray, point_data: _PointData,
               path: Path) -> None:
    """Binary STL: an 80-byte header, the face count, one 50-byte record per face.

    Written with numpy (the format is that small; importing trimesh for it cost 0.3-0.6 s
    of every study). Face normals are the unit cross products, as trimesh writes them.
    """
    _no_point_data("stl", point_data)
    tri = vertices[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    records = np.zeros(len(faces), dtype=_STL_RECORD)
    records["normal"] = np.divide(normal, length, out=np.zeros_like(normal), where=length > 0)
    records["vertices"] = tri
    header = b"heartspline binary STL".ljust(80, b" ")
    with atomic_open(path, "wb") as fh:
        fh.write(header + np.uint32(len(faces)).tobytes() + records.tobytes())


def _write_obj(vertices: FloatArray, faces: IntArray, point_data: _PointData,
               path: Path) -> None:
    _no_point_data("obj", point_data)
    text = _trimesh(vertices, faces).export(file_type="obj", include_normals=False,
                                            include_texture=False)
    with atomic_open(path, "w", newline="\n") as fh:
        fh.write(text)


def _write_ply(vertices: FloatArray, faces: IntArray, point_data: _PointData,
               path: Path) -> None:
    mesh = _trimesh(vertices, faces)
    for name, values in point_data.items():
        mesh.vertex_attributes[name] = values
    data = mesh.export(file_type="ply", encoding="binary", include_attributes=True)
    with atomic_open(path, "wb") as fh:
        fh.write(data)


def _write_vtu(vertices: FloatArray, faces: IntArray, point_data: _PointData,
               path: Path) -> None:
    import meshio

    mesh = meshio.Mesh(vertices, [("triangle", faces)], point_data=point_data)
    with atomic_path(path) as tmp:
        meshio.write(tmp, mesh, file_format="vtu", binary=True, compression="zlib")


def _write_vtp(vertices: FloatArray, faces: IntArray, point_data: _PointData,
               path: Path) -> None:
    from pyevtk.vtk import VtkFile, VtkPolyData

    xyz = tuple(np.ascontiguousarray(vertices[:, i], dtype=np.float64) for i in range(3))
    conn = np.ascontiguousarray(faces.ravel(), dtype=np.int64)
    offsets = np.arange(3, 3 * len(faces) + 1, 3, dtype=np.int64)  # end of each polygon
    data = {name: np.ascontiguousarray(v, dtype=np.float64) for name, v in point_data.items()}
    with atomic_path(path) as tmp:
        vtp = VtkFile(str(tmp.with_suffix("")), VtkPolyData)  # pyevtk adds ".vtp"
        vtp.openGrid()
        vtp.openPiece(npoints=len(vertices), npolys=len(faces))
        vtp.openElement("Points")
        vtp.addData("points", xyz)
        vtp.closeElement("Points")
        vtp.openElement("Polys")
        vtp.addData("connectivity", conn)
        vtp.addData("offsets", offsets)
        vtp.closeElement("Polys")
        if data:
            vtp.openData("Point", scalars=next(iter(data)))
            for name, values in data.items():
                vtp.addData(name, values)
            vtp.closeData("Point")
        vtp.closePiece()
        vtp.closeGrid()
        vtp.appendData(xyz).appendData(conn).appendData(offsets)
        for values in data.values():
            vtp.appendData(values)
        vtp.save()


#: Extension (lower case, no dot) -> writer ``(vertices, faces, point_data, path)``.
MESH_WRITERS: dict[str, _Writer] = {
    "stl": _write_stl,
    "ply": _write_ply,
    "obj": _write_obj,
    "vtp": _write_vtp,
    "vtu": _write_vtu,
}


def as_mesh(model_or_mesh: SurfaceModel | tuple[ArrayLike, ArrayLike],
            res: tuple[int, int] = (96, 48)) -> tuple[FloatArray, IntArray]:
    """Return the mesh of a model (tessellated at ``res``) or a checked (vertices, faces).

    Parameters
    ----------
    model_or_mesh : SurfaceModel or (vertices (V, 3), faces (F, 3))
        A model is tessellated with ``model.mesh(res)``; a pair is checked and returned.
    res : (int, int)
        Samples around (u) and along (v) for a model.

    Returns
    -------
    vertices : ndarray, shape (V, 3), world mm
    faces : ndarray of int, shape (F, 3)
    """
    if isinstance(model_or_mesh, tuple):
        verts = np.asarray(model_or_mesh[0], dtype=float)
        faces = np.asarray(model_or_mesh[1])
    else:
        verts, faces = model_or_mesh.mesh(res)
    if verts.ndim != 2 or verts.shape[1] != 3 or len(verts) < 3:
        raise InputError(f"mesh vertices must be (V, 3) with V >= 3; got shape {verts.shape}")
    if not np.all(np.isfinite(verts)):
        raise InputError("mesh vertices contain NaN or inf")
    if (faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0
            or not np.issubdtype(faces.dtype, np.integer)):
        raise InputError(f"mesh faces must be a non-empty (F, 3) integer array; got "
                         f"{faces.dtype} of shape {faces.shape}")
    if faces.min() < 0 or faces.max() >= len(verts):
        raise InputError(f"mesh faces index vertices {faces.min()}..{faces.max()} but there "
                         f"are {len(verts)} vertices")
    return verts, faces.astype(np.intp)


def _point_data(scalars: Scalars | None, vertices: FloatArray) -> _PointData:
    out: _PointData = {}
    for name, value in (scalars or {}).items():
        arr = np.asarray(value(vertices) if callable(value) else value, dtype=float)
        if arr.shape != (len(vertices),) or not np.all(np.isfinite(arr)):
            raise InputError(f"scalars {name!r} must hold one finite value per vertex, shape "
                             f"({len(vertices)},); got {arr.shape}. Compute it on the "
                             "vertices of model.mesh(res) and pass (vertices, faces), or pass "
                             "a function of the vertices")
        if not name.isidentifier():
            raise InputError(f"scalars name {name!r} must be a plain identifier such as "
                             "'residual_mm' (PLY and VTK readers reject spaces)")
        out[name] = arr
    return out


def write_mesh(model_or_mesh: SurfaceModel | tuple[ArrayLike, ArrayLike],
               path: str | os.PathLike[str], *, res: tuple[int, int] = (96, 48),
               format: str | None = None, scalars: Scalars | None = None) -> Path:
    """Write a model's (or a given) triangle mesh as STL, PLY, OBJ, VTP or VTU.

    Parameters
    ----------
    model_or_mesh : SurfaceModel or (vertices (V, 3), faces (F, 3))
        A closed model gives a watertight, outward mesh with the base cap
        (:meth:`~heartspline.models.ModelBase.mesh` at ``res``).
    path : str or path-like
        Target file; the extension picks the format unless ``format`` is given.
    res : (int, int)
        Samples around (u) and along (v) when a model is tessellated.
    format : {"stl", "ply", "obj", "vtp", "vtu"}, optional
        Override the extension.
    scalars : mapping of str to array or callable, optional
        Per-vertex point data, e.g. ``{"thickness_mm": t}`` with ``t`` of shape (V,), or
        ``{"thickness_mm": lambda v: hs.distance(endo, v)}`` evaluated on the vertices
        (V, 3) world mm. Written by PLY (vertex properties) and VTP / VTU
        (PointData); STL and OBJ cannot hold them and raise.

    Returns
    -------
    Path
        The file written. Coordinates are world mm.

    Raises
    ------
    InputError
        Unknown format, malformed mesh or scalars, or scalars for STL/OBJ.
    OutputError
        The file cannot be written.
    """
    target = Path(path)
    fmt = (format or target.suffix.lstrip(".")).lower()
    if fmt not in MESH_WRITERS:
        raise InputError(f"cannot write a mesh as {fmt!r} ({target.name}); use one of "
                         f"{sorted(MESH_WRITERS)} as the extension or format=")
    vertices, faces = as_mesh(model_or_mesh, res)
    MESH_WRITERS[fmt](vertices, faces, _point_data(scalars, vertices), target)
    return target


# -- reading meshes from other tools ------------------------------------------------------
MESH_READ_SUFFIXES = (".stl", ".obj", ".ply", ".vtk", ".vtp")
"""File types :func:`read_mesh` reads (PLY is also read, and sniffed, as a point cloud)."""

_VTK_TYPES = {"Float32": "<f4", "Float64": "<f8", "Int8": "<i1", "UInt8": "<u1",
              "Int16": "<i2", "UInt16": "<u2", "Int32": "<i4", "UInt32": "<u4",
              "Int64": "<i8", "UInt64": "<u8"}


def _is_binary_stl(p: Path) -> bool:
    head = head_bytes(p, 84)
    if len(head) < 84:
        return False
    n = int(np.frombuffer(head[80:84], "<u4")[0])
    return p.stat().st_size == 84 + 50 * n


def sniff_mesh(path: str | Path) -> bool:
    """Tell whether ``path`` is an STL, OBJ, legacy VTK or VTP surface file, by content.

    STL: binary (its size is 84 + 50 x the face count in its header) or text starting
    ``solid`` with ``facet``; OBJ: a ``.obj`` with ``v`` lines; VTK: the
    ``# vtk DataFile`` line; VTP: XML declaring ``type="PolyData"``.
    """
    p = Path(path)
    if not p.is_file():
        return False
    head = head_bytes(p, 512)
    suffix = p.suffix.lower()
    if head.startswith(b"# vtk DataFile"):
        return True
    if b"<VTKFile" in head and b'type="PolyData"' in head:
        return True
    if suffix == ".stl":
        return _is_binary_stl(p) or (head.lstrip().startswith(b"solid") and b"facet" in head)
    if suffix == ".obj":
        return re.search(rb"(^|\n)v\s", head) is not None
    return False


def _vtk_decode(raw: bytes, dtype: str, header: str, compressed: bool) -> bytes:
    """Payload bytes of one binary VTK DataArray block (after base64 decoding, if any).

    A zlib block is inflated to at most the size its header declares, so a block that
    inflates further (a zlib bomb) cannot take more memory than the header said.
    """
    hsize = 8 if header == "UInt64" else 4
    hdt = "<u8" if hsize == 8 else "<u4"
    if not compressed:
        n = int(np.frombuffer(raw[:hsize], hdt)[0])
        return raw[hsize:hsize + n]
    nblocks, block, last = (int(v) for v in np.frombuffer(raw[:3 * hsize], hdt))
    sizes = np.frombuffer(raw[3 * hsize:(3 + nblocks) * hsize], hdt).astype(int)
    start = (3 + nblocks) * hsize
    out = []
    for k, size in enumerate(sizes):
        limit = last if k == nblocks - 1 and last else block
        out.append(zlib.decompressobj().decompress(raw[start:start + size], limit))
        start += size
    return b"".join(out)


def _vtk_base64(text: bytes, header: str, compressed: bool) -> bytes:
    """Raw block bytes from base64 text; VTK may encode the header apart from the data."""
    hsize = 8 if header == "UInt64" else 4
    hdt = "<u8" if hsize == 8 else "<u4"

    def b64len(n: int) -> int:
        return 4 * ((n + 2) // 3)

    first = base64.b64decode(text[:b64len(hsize)])[:hsize]
    n_head = hsize * (3 + int(np.frombuffer(first, hdt)[0])) if compressed else hsize
    cut = b64len(n_head)
    if text[:cut].endswith(b"="):  # padded: the header was encoded on its own
        return base64.b64decode(text[:cut])[:n_head] + base64.b64decode(text[cut:])
    return base64.b64decode(text)


def _vtp_points(p: Path) -> FloatArray:
    """The ``Points`` array of a VTK XML PolyData file, shape (N, 3)."""
    data = p.read_bytes()
    cut = data.find(b"<AppendedData")
    appended = b""
    xml_part = data
    if cut >= 0:
        body = data[cut:]
        start = body.find(b"_")
        end = body.rfind(b"</AppendedData>")
        appended = body[start + 1:end if end > 0 else len(body)]
        encoding = re.search(rb'encoding="(\w+)"', body[:start] if start > 0 else b"")
        if encoding and encoding.group(1) == b"base64":
            appended = appended.strip()
        xml_part = data[:cut] + b"</PolyData></VTKFile>" if b"</PolyData>" not in data[:cut] \
            else data[:cut] + b"</VTKFile>"
    root = ET.fromstring(xml_part)
    header = root.get("header_type", "UInt32")
    compressed = root.get("compressor") is not None
    if root.get("byte_order", "LittleEndian") != "LittleEndian":
        raise ReaderError(f"{p}: big-endian VTP is not supported; re-save it little-endian")
    arr = root.find(".//Piece/Points/DataArray")
    if arr is None:
        raise ReaderError(f"{p}: the VTP file has no Points array; expected a PolyData "
                          "piece with points")
    dtype = _VTK_TYPES.get(arr.get("type", ""))
    if dtype is None:
        raise ReaderError(f"{p}: unsupported VTP point type {arr.get('type')!r}")
    fmt = arr.get("format", "ascii")
    if fmt == "ascii":
        values = np.array((arr.text or "").split(), dtype=float)
    elif fmt == "binary":
        raw = _vtk_base64("".join((arr.text or "").split()).encode(), header, compressed)
        values = np.frombuffer(_vtk_decode(raw, dtype, header, compressed), dtype)
    elif fmt == "appended":
        off = int(arr.get("offset", "0"))
        chunk = appended[off:]
        if b"encoding=\"base64\"" in data[cut:cut + 200]:
            chunk = _vtk_base64(chunk, header, compressed)
        values = np.frombuffer(_vtk_decode(chunk, dtype, header, compressed), dtype)
    else:
        raise ReaderError(f"{p}: unknown VTP data format {fmt!r}")
    n_comp = int(arr.get("NumberOfComponents", "3"))
    if n_comp != 3 or values.size % 3:
        raise ReaderError(f"{p}: the VTP Points array has {n_comp} components and "
                          f"{values.size} values; expected x, y, z per point")
    return np.asarray(values, dtype=float).reshape(-1, 3)


#: float64 copies of the vertices that reading a mesh holds at its peak (see the module).
_MESH_COPIES = 3
_BYTES_PER_VERTEX = {"obj": 8, "stl": 13, "vtk": 6}  # the shortest text line of one vertex
_VTP_POINTS = re.compile(rb"<Piece\b[^>]*?\bNumberOfPoints\s*=\s*[\"'](\d+)[\"']")
_VTK_SIZE = re.compile(rb"^\s*(POINTS|DIMENSIONS)\s+(\d+)(?:\s+(\d+)\s+(\d+))?", re.I)


def _vtp_declared_points(p: Path) -> int:
    """The sum of ``NumberOfPoints`` over a VTP's pieces, read in chunks up to its raw data.

    Each chunk keeps the last 4 KiB of the one before (a tag cut in two is read whole
    next time) and counts the tags that start before that overlap, so none counts twice.
    """
    total, buf, overlap = 0, b"", 4096
    with open(p, "rb") as fh:
        while chunk := fh.read(1 << 20):
            buf += chunk
            stop = buf.find(b"<AppendedData")  # raw bytes follow: no tag to read there
            if stop >= 0:
                return total + sum(int(m.group(1)) for m in _VTP_POINTS.finditer(buf[:stop]))
            cut = max(len(buf) - overlap, 0)
            total += sum(int(m.group(1)) for m in _VTP_POINTS.finditer(buf) if m.start() < cut)
            buf = buf[cut:]
    return total + sum(int(m.group(1)) for m in _VTP_POINTS.finditer(buf))


def _vtk_declared_points(p: Path) -> int | None:
    """The point count a legacy VTK header declares (``POINTS n`` or ``DIMENSIONS``)."""
    with open(p, "rb") as fh:
        for _ in range(64):  # the header lines come first; binary data follows POINTS
            line = fh.readline(4096)
            if not line:
                break
            m = _VTK_SIZE.match(line)
            if m:
                dims = [int(v) for v in m.groups()[1:] if v is not None]
                return int(np.prod(dims, dtype=object))
    return None


def _read_vtk(p: Path) -> FloatArray:
    """The points of a legacy VTK file, through meshio.

    meshio prints why it cannot read a file and then calls ``sys.exit(1)`` (a POLYDATA
    dataset, which it does not read, or a damaged file); that is caught here and its
    words become the message of a :class:`ReaderError`.
    """
    import meshio

    said = io.StringIO()
    try:
        with contextlib.redirect_stdout(said), contextlib.redirect_stderr(said):
            return np.asarray(meshio.read(p, file_format="vtk").points, dtype=float)
    except SystemExit:
        why = " ".join(said.getvalue().split())[:300] or "meshio gave up"
        raise ReaderError(f"{p}: not a readable VTK mesh ({why}); expected a legacy VTK "
                          "UNSTRUCTURED_GRID (or save the surface as .vtp, .stl or .ply)"
                          ) from None


def _check_mesh_budget(p: Path, kind: str) -> None:
    """Refuse, before parsing, a mesh whose declared (or bounded) size exceeds the budget.

    Raises
    ------
    ReaderError
        A binary STL shorter than its header's triangle count needs.
    InputError
        The vertices it declares need more than the memory budget.
    """
    size = p.stat().st_size
    if kind == "ply":
        check_ply_budget(p)
        return
    if kind == "stl":
        head = head_bytes(p, 84)
        n = int(np.frombuffer(head[80:84], "<u4")[0]) if len(head) == 84 else 0
        binary = len(head) == 84 and (size == 84 + 50 * n or not head.startswith(b"solid"))
        if binary:
            if size < 84 + 50 * n:
                raise ReaderError(f"{p}: the binary STL header declares {n:,} triangles "
                                  f"(84 + 50 x {n:,} = {84 + 50 * n:,} bytes) but the file "
                                  f"has {size:,} bytes; the file is truncated or damaged")
            check_budget((n, 3, 3), np.float64, f"{p}: binary STL triangles (3 vertices each)",
                         copies=_MESH_COPIES)
            return
    if kind in ("stl", "obj"):
        check_budget((size // _BYTES_PER_VERTEX[kind], 3), np.float64,
                     f"{p}: text {kind.upper()} vertices", copies=_MESH_COPIES,
                     found=f"its size ({size:,} bytes) bounds them at")
        return
    declared = _vtp_declared_points(p) if kind == "vtp" else _vtk_declared_points(p)
    if declared is None:  # no POINTS line in the header: the file size bounds them
        check_budget((size // _BYTES_PER_VERTEX["vtk"], 3), np.float64,
                     f"{p}: VTK points", copies=_MESH_COPIES,
                     found=f"its size ({size:,} bytes) bounds them at")
    else:
        check_budget((declared, 3), np.float64, f"{p}: {kind.upper()} points",
                     copies=_MESH_COPIES)


def read_mesh(path: str | Path) -> FloatArray:
    """Read the vertices of a surface mesh as points.

    Parameters
    ----------
    path : str or Path
        ``.stl`` (binary or text), ``.obj``, ``.ply`` (trimesh), ``.vtk`` (legacy, meshio)
        or ``.vtp`` (VTK XML PolyData).

    Returns
    -------
    ndarray, shape (N, 3)
        The distinct vertices, world mm (as stored; no unit conversion), in file order
        of first appearance: STL repeats every vertex per face, and each is kept once.

    Raises
    ------
    ReaderError
        Missing file, unknown type, a file the library cannot parse (a binary STL shorter
        than its header says), no vertices, or vertices with NaN or inf, or beyond 10 m
        from the origin.
    InputError
        The vertices the file declares (or, for text STL and OBJ, its size allows) need
        more than the memory budget; checked before the file is parsed.
    """
    p = Path(path)
    if not p.is_file():
        raise ReaderError(f"{p}: no such file; expected a mesh ({', '.join(MESH_READ_SUFFIXES)})")
    suffix = p.suffix.lower()
    head = head_bytes(p, 512)
    if suffix == ".vtp" or (b"<VTKFile" in head and b"PolyData" in head):
        kind = "vtp"
    elif suffix == ".vtk" or head.startswith(b"# vtk DataFile"):
        kind = "vtk"
    elif suffix in (".stl", ".obj", ".ply"):
        kind = suffix[1:]
    else:
        raise ReaderError(f"{p}: unknown mesh type {suffix!r}; expected one of "
                          f"{', '.join(MESH_READ_SUFFIXES)}")
    _check_mesh_budget(p, kind)
    try:
        if kind == "vtp":
            pts = _vtp_points(p)
        elif kind == "vtk":
            pts = _read_vtk(p)
        else:
            import trimesh

            geom = trimesh.load(str(p), file_type=kind, process=False, force="mesh")
            pts = np.asarray(getattr(geom, "vertices", np.empty((0, 3))), dtype=float)
    except ReaderError:
        raise
    except Exception as exc:  # the mesh libraries raise many types for a damaged file
        raise ReaderError(f"{p}: not a readable {suffix[1:].upper()} mesh ({exc}); expected "
                          "a surface mesh written by a mesh tool") from None
    if pts.ndim != 2 or pts.shape[1] < 3 or len(pts) == 0:
        raise ReaderError(f"{p}: the mesh has no vertices; expected a surface mesh with "
                          "at least one triangle")
    pts = np.ascontiguousarray(pts[:, :3], dtype=float)
    bad = ~np.all(np.isfinite(pts), axis=1)
    if bad.any():
        raise ReaderError(f"{p}: {int(bad.sum())} mesh vertices contain NaN or inf (first "
                          f"at index {int(np.flatnonzero(bad)[0])}); repair the mesh")
    check_coordinates(pts, str(p), "mesh vertex")
    _, first = np.unique(pts, axis=0, return_index=True)
    return np.ascontiguousarray(pts[np.sort(first)])
