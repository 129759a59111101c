"""NRRD volumes and 3D Slicer segmentations (.seg.nrrd), written here with pynrrd."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from heartspline.errors import ReaderError
from heartspline.imaging.readers import read_nrrd
from heartspline.io.read import sniff

SB = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "sunnybrook-SC-HF-I-1"


def _write(path: Path, data: np.ndarray, affine: np.ndarray, space: str = "LPS",
           extra: dict[str, object] | None = None, list_axis: bool = False) -> Path:
    """``data`` (z, y, x), or (t, z, y, x) with ``list_axis``, as NRRD (its axes reversed)."""
    import nrrd

    dirs = affine[:3, :3].T                                 # one row per axis x, y, z
    if list_axis:
        data = np.moveaxis(data, 0, -1)                     # C last = NRRD's first axis
        dirs = np.vstack([np.full(3, np.nan), dirs])
    header = {"space": {"LPS": "left-posterior-superior", "RAS": "right-anterior-superior"
                        }.get(space, space),
              "space directions": dirs, "space origin": affine[:3, 3],
              "kinds": (["list"] if list_axis else []) + ["domain"] * 3, **(extra or {})}
    nrrd.write(str(path), np.ascontiguousarray(data), header, index_order="C")
    return path


def _oblique() -> np.ndarray:
    rot = np.linalg.qr(np.random.default_rng(3).normal(size=(3, 3)))[0]
    affine = np.eye(4)
    affine[:3, :3] = rot * [0.8, 0.9, 6.0]
    affine[:3, 3] = [-12.0, 40.5, 7.25]
    return affine


@pytest.mark.parametrize("space", ["LPS", "RAS"])
def test_an_oblique_image_keeps_its_grid_and_space(tmp_path: Path, space: str) -> None:
    data = np.random.default_rng(0).normal(100, 30, (5, 6, 7))
    path = _write(tmp_path / "image.nrrd", data, _oblique(), space)
    vol = read_nrrd(path)
    assert vol.data.dtype == np.float32 and vol.meta["world_frame"] == space
    np.testing.assert_allclose(vol.data, data.astype(np.float32))
    np.testing.assert_allclose(vol.affine, _oblique(), atol=1e-12)
    assert sniff(path) == "nrrd"


def test_a_fourth_axis_is_the_phases(tmp_path: Path) -> None:
    data = np.random.default_rng(1).uniform(0, 500, (3, 5, 6, 7)).astype(np.float32)
    vol = read_nrrd(_write(tmp_path / "cine.nrrd", data, _oblique(), list_axis=True))
    assert vol.data.shape == (3, 5, 6, 7)
    np.testing.assert_array_equal(vol.data, data)


@pytest.mark.parametrize("header, message", [
    ({"space": "scanner-xyz"}, "NRRD space 'scanner-xyz'; expected left-posterior-superior"),
    ({"space directions": None}, "gives neither 'space directions' nor 'spacings'"),
])
def test_a_header_without_patient_geometry_is_refused(tmp_path: Path, header: dict[str, object],
                                                      message: str) -> None:
    import nrrd

    path = _write(tmp_path / "a.nrrd", np.zeros((2, 3, 4)), np.eye(4))
    data, h = nrrd.read(str(path), index_order="C")
    for key, value in header.items():
        if value is None:
            h.pop(key)
            h.pop("space origin")
            h.pop("space")
        else:
            h[key] = value
    nrrd.write(str(path), data, h, index_order="C")
    with pytest.raises(ReaderError, match=message):
        read_nrrd(path)


def _hand_written(path: Path, fields: str, data: bytes) -> Path:
    path.write_bytes(b"NRRD0004\n" + fields.encode() + b"\n" + data)
    return path


def test_a_hand_written_header_maps_voxels_to_world_as_the_format_says(tmp_path: Path) -> None:
    """NRRD: the first axis runs fastest; space directions give each axis's world step."""
    fields = ("type: uint8\ndimension: 3\nspace: left-posterior-superior\nsizes: 4 3 2\n"
              "space directions: (0,2,0) (1,0,0) (0,0,3)\nkinds: domain domain domain\n"
              "endian: little\nencoding: raw\nspace origin: (10,20,30)\n")
    vol = read_nrrd(_hand_written(tmp_path / "a.nrrd", fields, bytes(range(24))))
    assert vol.data.shape == (2, 3, 4) and vol.meta["world_frame"] == "LPS"
    i, j, k = 3, 1, 1                                   # byte i + 4 j + 12 k
    assert vol.data[k, j, i] == i + 4 * j + 12 * k
    world = vol.affine @ [i, j, k, 1.0]
    np.testing.assert_allclose(world[:3], [10 + 1 * j, 20 + 2 * i, 30 + 3 * k])


def test_spacings_without_a_space_give_an_image_frame(tmp_path: Path) -> None:
    fields = ("type: short\ndimension: 3\nsizes: 2 2 2\nspacings: 0.5 0.5 4\n"
              "endian: little\nencoding: raw\n")
    vol = read_nrrd(_hand_written(tmp_path / "a.nrrd", fields, np.arange(8, dtype="<i2")
                                  .tobytes()))
    assert vol.meta["world_frame"] == "image"       # no patient frame: no LPS/RAS flip
    np.testing.assert_allclose(np.diag(vol.affine), [0.5, 0.5, 4.0, 1.0])


@pytest.mark.parametrize("fields, message", [
    ("type: uint8\ndimension: 4\nsizes: 3 2 2 2\nkinds: RGB-color domain domain domain\n"
     "space: left-posterior-superior\nspace directions: none (1,0,0) (0,1,0) (0,0,1)\n"
     "encoding: raw\n", "fourth axis is of kind 'rgb-color'"),
    ("type: uint8\nsizes: 2 2 2\nencoding: raw\n", "header lacks dimension"),
])
def test_components_and_damaged_headers_are_refused(tmp_path: Path, fields: str,
                                                    message: str) -> None:
    with pytest.raises(ReaderError, match=message):
        read_nrrd(_hand_written(tmp_path / "a.nrrd", fields, bytes(24)))


def test_a_detached_header_and_time_last_phases(tmp_path: Path) -> None:
    data = np.arange(2 * 3 * 4 * 5, dtype="<f4").reshape(5, 4, 3, 2)  # C order: t, z, y, x
    (tmp_path / "cine.raw").write_bytes(np.ascontiguousarray(data.transpose(1, 2, 3, 0))
                                        .tobytes())             # file order x, y, z, t
    (tmp_path / "cine.nhdr").write_text(
        "NRRD0004\ntype: float\ndimension: 4\nsizes: 5 2 3 4\n"
        "space: right-anterior-superior\n"
        "space directions: none (1,0,0) (0,1,0) (0,0,8)\nkinds: time domain domain domain\n"
        "endian: little\nencoding: raw\ndata file: cine.raw\n")
    vol = read_nrrd(tmp_path / "cine.nhdr")
    assert vol.data.shape == (5, 4, 3, 2) and vol.meta["world_frame"] == "RAS"
    np.testing.assert_array_equal(vol.data, data)


def test_overlapping_layers_keep_the_inner_structure(tmp_path: Path) -> None:
    """A filled epicardium (layer 0) around the cavity (layer 1): the cavity survives."""
    epi = np.zeros((4, 8, 8), np.uint8)
    epi[1:3, 1:7, 1:7] = 1
    cavity = np.zeros_like(epi)
    cavity[1:3, 3:5, 3:5] = 1
    keys = {"Segment0_Name": "LV epicardium", "Segment0_LabelValue": "1", "Segment0_Layer": "0",
            "Segment1_Name": "LV cavity", "Segment1_LabelValue": "1", "Segment1_Layer": "1"}
    path = _write(tmp_path / "s.seg.nrrd", np.stack([epi, cavity]), np.eye(4), extra=keys,
                  list_axis=True)
    with pytest.warns(UserWarning, match="overlap in 8 voxels; each such voxel is given to the "
                      "smaller segment"):
        vol = read_nrrd(path)
    assert vol.meta["segments"] == {1: "LV epicardium", 2: "LV cavity"}
    assert np.count_nonzero(vol.data == 2) == 8 and np.count_nonzero(vol.data == 1) == 64


def test_a_truncated_file_is_refused(tmp_path: Path) -> None:
    path = _write(tmp_path / "a.nrrd", np.random.default_rng(2).normal(size=(8, 9, 10)),
                  np.eye(4))
    path.write_bytes(path.read_bytes()[:-200])
    with pytest.raises(ReaderError, match="NRRD data cannot be read"):
        read_nrrd(path)


def _segmentation(path: Path, ed: object, layered: bool) -> Path:
    """3D Slicer's .seg.nrrd of an ACDC map: LV 3 and myocardium 2 (RV 1 left out)."""
    labels = np.asarray(ed.data)                            # type: ignore[attr-defined]
    affine = ed.affine                                      # type: ignore[attr-defined]
    if not layered:
        data = np.where(np.isin(labels, (2, 3)), labels, 0).astype(np.uint8)
        keys = {"Segment0_Name": "LV cavity", "Segment0_LabelValue": "3",
                "Segment0_Layer": "0", "Segment1_Name": "LV myocardium",
                "Segment1_LabelValue": "2", "Segment1_Layer": "0"}
        return _write(path, data, affine, extra=keys)
    data = np.stack([(labels == 3), (labels == 2)]).astype(np.uint8)  # both value 1
    keys = {"Segment0_Name": "LV cavity", "Segment0_LabelValue": "1", "Segment0_Layer": "0",
            "Segment1_Name": "LV myocardium", "Segment1_LabelValue": "1",
            "Segment1_Layer": "1"}
    return _write(path, data, affine, extra=keys, list_axis=True)


@pytest.mark.parametrize("layered", [False, True])
def test_slicer_segmentations_of_sunnybrook_give_the_nifti_figures(tmp_path: Path,
                                                                    layered: bool) -> None:
    """Sunnybrook's expert ED/ES contours as .seg.nrrd: ef as from the ACDC NIfTI maps."""
    if not SB.is_dir():
        pytest.skip(f"real data not found at {SB} (../shared/data is not in the repository)")
    from heartspline.cli import main
    from heartspline.io import read
    from heartspline.io.rasterize import contours_to_labelmap

    case = read(SB)
    paths = [_segmentation(tmp_path / f"{name}.seg.nrrd", contours_to_labelmap(case, t, "acdc"),
                           layered) for name, t in (("ed", 18), ("es", 7))]
    vol = read_nrrd(paths[0])
    assert sorted(vol.meta["segments"].values()) == ["LV cavity", "LV myocardium"]
    assert sniff(paths[0]) == "labelmap"
    assert main(["ef", *map(str, paths), "--out", str(tmp_path / "out"), "--no-figures",
                 "-q"]) == 0
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    # the ACDC NIfTI maps of the same contours: 196.2 / 146.4 ml, EF 25.4 %, 119.1 g
    assert m["edv_ml"] == pytest.approx(196.2, abs=0.1)
    assert m["esv_ml"] == pytest.approx(146.4, abs=0.1)
    assert m["lv_mass_g"] == pytest.approx(119.1, abs=0.1)
