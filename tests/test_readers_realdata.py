"""Readers on the real cases in ../shared/data: Sunnybrook cine + contours, biv-me series."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from heartspline.geometry import ContourStack
from heartspline.imaging.readers import list_series, read_dicom
from heartspline.io import read
from heartspline.io.contours import GuidePoints, SunnybrookCase

DATA = Path(__file__).parents[1] / ".." / "shared" / "data"
SB = DATA / "sunnybrook-SC-HF-I-1"
BIVME = DATA / "bivme-patient1"


def _need(path: Path) -> None:
    if not path.is_dir():
        pytest.skip(f"real data not found at {path} (the shared data folder is absent)")


def _digest(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def _shoelace(p2: np.ndarray) -> float:
    x, y = p2[:, 0], p2[:, 1]
    return float(0.5 * abs(np.sum(x * np.roll(y, -1) - y * np.roll(x, -1))))


@pytest.fixture(scope="module")
def sunnybrook() -> tuple[SunnybrookCase, dict[str, str], dict[str, str]]:
    _need(SB)
    before = _digest(SB)
    case = read(SB)
    return case, before, _digest(SB)


@pytest.fixture(scope="module")
def bivme() -> dict[str, object]:
    _need(BIVME)
    return {"volume": read_dicom(BIVME / "dicoms"),
            "gp": read(BIVME / "guidepoints" / "GPFile_000.txt")}


def test_sunnybrook_is_read_as_a_12_slice_20_phase_cine(sunnybrook):
    case, _, _ = sunnybrook
    assert isinstance(case, SunnybrookCase)
    vol = case.volume
    assert vol.data.shape == (20, 12, 256, 256)
    dz, dy, dx = vol.spacing
    assert dz == pytest.approx(10.0, abs=1e-3)        # from ImagePositionPatient
    assert dy == pytest.approx(1.367188, abs=1e-5)
    assert dx == pytest.approx(1.367188, abs=1e-5)
    assert vol.meta["world_frame"] == "LPS"
    assert np.all(np.diff(vol.trigger_times_ms) > 0)
    # the affine is oblique: no column is along a world axis
    cols = vol.affine[:3, :3] / np.linalg.norm(vol.affine[:3, :3], axis=0)
    assert np.max(np.abs(cols)) < 0.99


def test_sunnybrook_slice_order_follows_image_position_not_slice_location(sunnybrook):
    import pydicom

    case, _, _ = sunnybrook
    vol = case.volume
    for z in (0, 5, 11):
        ds = pydicom.dcmread(SB / "images" / vol.meta["files"][3][z], stop_before_pixels=True)
        ipp = np.array([float(v) for v in ds.ImagePositionPatient])
        # IPP is written with 3 decimals; the affine is the line through all of them
        np.testing.assert_allclose(vol.index_to_world([z, 0, 0]), ipp, atol=1e-3)
        raw = pydicom.dcmread(SB / "images" / vol.meta["files"][3][z]).pixel_array
        np.testing.assert_array_equal(vol.data[3, z], raw.astype(np.float32))


def test_sunnybrook_image_numbers_map_to_phase_and_slice_like_the_readme_formula(sunnybrook):
    case, _, _ = sunnybrook
    assert len(case.images) == 18                    # 27 contour files on 18 images
    for n, (phase, z) in case.images.items():
        assert (phase, z) == ((n - 1) % 20, (n - 1) // 20)
    files = case.volume.meta["files"]                # every image, from the headers
    for phase in range(20):
        for z in range(12):
            n = int(Path(files[phase][z]).stem.split("-")[-1])
            assert (phase, z) == ((n - 1) % 20, (n - 1) // 20)


def test_sunnybrook_contours_lie_on_their_slice_at_the_readme_phases(sunnybrook):
    case, _, _ = sunnybrook
    assert sorted(case.contours) == [(7, "endo"), (18, "endo"), (18, "epi")]
    for entries in case.contours.values():
        for z, poly in entries:
            idx = case.volume.world_to_index(poly)
            np.testing.assert_allclose(idx[:, 0], z, atol=1e-9)
            assert np.all((idx[:, 1:] > 0) & (idx[:, 1:] < 255))


@pytest.mark.parametrize(("phase", "kind", "ml"), [(18, "endo", 191.3), (7, "endo", 141.3)])
def test_sunnybrook_disc_summation_reproduces_readme_volumes(sunnybrook, phase, kind, ml):
    case, _, _ = sunnybrook
    dz, dy, dx = case.volume.spacing
    total = 0.0
    for _, poly in case.contours[(phase, kind)]:
        idx = case.volume.world_to_index(poly)
        total += _shoelace(idx[:, [2, 1]] * [dx, dy]) * dz
    assert total / 1000.0 == pytest.approx(ml, rel=0.005)


def test_sunnybrook_myocardium_at_ed_matches_readme(sunnybrook):
    case, _, _ = sunnybrook
    dz, dy, dx = case.volume.spacing

    def disc(kind: str) -> dict[int, float]:
        return {z: _shoelace(case.volume.world_to_index(p)[:, [2, 1]] * [dx, dy]) * dz
                for z, p in case.contours[(18, kind)]}

    endo, epi = disc("endo"), disc("epi")
    myo = sum(epi.values()) - sum(endo[z] for z in epi)
    assert myo / 1000.0 == pytest.approx(111.2, rel=0.005)


def test_sunnybrook_contour_stack_runs_apex_to_base(sunnybrook):
    case, _, _ = sunnybrook
    st = case.stack(18, "endo")
    assert isinstance(st, ContourStack)
    assert st.n_slices == 9 and st.label == "endo"
    heights = [float(st.frame.to_local(st.slice_points(j))[:, 2].mean()) for j in range(9)]
    np.testing.assert_allclose(np.diff(heights), 10.0, atol=1e-3)
    areas = [_shoelace(st.frame.to_local(st.slice_points(j))[:, :2]) for j in range(9)]
    assert areas[0] < areas[-1]                      # apex first: the small end
    assert st.meta["volume_slices"] == [10, 9, 8, 7, 6, 5, 4, 3, 2]


def test_sunnybrook_files_are_unchanged_by_reading(sunnybrook):
    _, before, after = sunnybrook
    assert len(before) == 267 and before == after


def test_bivme_series_assemble_into_one_oblique_cine_stack(bivme):
    vol = bivme["volume"]
    assert vol.data.shape == (25, 6, 208, 256)
    assert len(vol.meta["series_uids"]) == 6
    dz, dy, dx = vol.spacing
    assert (dy, dx) == pytest.approx((1.40625, 1.40625), abs=1e-5)
    assert dz == pytest.approx(17.7, abs=0.01)
    cols = vol.affine[:3, :3] / np.linalg.norm(vol.affine[:3, :3], axis=0)
    assert np.max(np.abs(cols)) < 0.95          # oblique, not axis-aligned
    np.testing.assert_allclose(np.diff(vol.trigger_times_ms), 33.15, atol=0.05)


def test_bivme_list_series_summarises_six_single_position_series():
    _need(BIVME)
    infos = list_series(BIVME / "dicoms")
    assert [i.number for i in infos] == [7001, 8001, 9001, 10001, 11001, 12001]
    assert all((i.n_files, i.rows, i.cols, i.n_positions) == (25, 208, 256, 1) for i in infos)
    one = read_dicom(BIVME / "dicoms", series=9001)
    assert one.data.shape == (25, 1, 208, 256)


def _challenge_layout(tmp_path: Path, prefix: str = "0004") -> Path:
    """The case as the MICCAI 2009 challenge ships it: cine files IM-SSSS-NNNN.dcm with a
    series prefix of their own beside a localiser IM-0001-*, contours under
    contours-manual/IRCCI-expert/ still naming IM-0001-NNNN."""
    import shutil

    import pydicom
    from pydicom.uid import generate_uid

    case = tmp_path / "SC-HF-I-01"
    shutil.copytree(SB / "contours", case / "contours-manual" / "IRCCI-expert")
    (case / "images").mkdir()
    files = sorted((SB / "images").glob("*.dcm"))
    for f in files:
        shutil.copy(f, case / "images" / f.name.replace("IM-0001-", f"IM-{prefix}-"))
    uid = generate_uid()
    for k, f in enumerate(files[:3]):
        ds = pydicom.dcmread(f)
        ds.SeriesInstanceUID, ds.SeriesNumber, ds.SOPInstanceUID = uid, 1, generate_uid()
        ds.ImageOrientationPatient = [1, 0, 0, 0, 0, 1] if k else [1, 0, 0, 0, 1, 0]
        ds.save_as(case / "images" / f"IM-0001-{k + 1:04d}.dcm")
    return case


def test_sunnybrook_in_the_challenge_layout_reads_the_same_contours(sunnybrook, tmp_path):
    case, _, _ = sunnybrook
    with pytest.warns(UserWarning):                    # the localiser is left out, by name
        other = read(_challenge_layout(tmp_path))
    assert other.contours.keys() == case.contours.keys()
    for key, slices in case.contours.items():
        for (z, pts), (z2, pts2) in zip(slices, other.contours[key], strict=True):
            assert z == z2
            np.testing.assert_allclose(pts2, pts)


def test_sunnybrook_with_two_series_holding_every_number_is_refused(tmp_path):
    _need(SB)
    import shutil

    from heartspline.errors import ReaderError

    case = _challenge_layout(tmp_path)
    for f in sorted((case / "images").glob("IM-0004-*.dcm")):
        shutil.copy(f, f.with_name(f.name.replace("IM-0004-", "IM-0005-")))
    with pytest.raises(ReaderError, match="2 series hold every contoured image number "
                       "\\(IM-0004-\\*, IM-0005-\\*\\)"):
        read(case)


def test_bivme_exported_with_long_axis_views_reads_the_same_short_axis_stack(bivme, tmp_path):
    """A whole study export: the six short-axis series beside 4- and 2-chamber cines."""
    import shutil

    import pydicom
    from pydicom.uid import generate_uid

    study = tmp_path / "study"
    shutil.copytree(BIVME / "dicoms", study)
    for name, series, number in (("cine_4ch", "Se1", 2001), ("cine_2ch", "Se2", 3001)):
        uid = generate_uid()
        (study / name).mkdir()
        for k, f in enumerate(sorted((BIVME / "dicoms" / series).glob("*.dcm"))):
            ds = pydicom.dcmread(f)
            row, col = np.asarray(ds.ImageOrientationPatient[:3], float), \
                np.asarray(ds.ImageOrientationPatient[3:], float)
            ds.ImageOrientationPatient = [*row, *np.cross(row, col)]  # through the SA normal
            ds.SeriesInstanceUID, ds.SeriesNumber, ds.SeriesDescription = uid, number, name
            ds.SOPInstanceUID = generate_uid()
            ds.save_as(study / name / f"{k:03d}.dcm")
    with pytest.warns(UserWarning, match="8 series found; reading the cine stack, 6 "
                      "single-position series 7001, .*left out: series 2001 'cine_4ch'"):
        vol = read_dicom(study)
    ref = bivme["volume"]
    assert vol.meta["series_numbers"] == ref.meta["series_numbers"]
    np.testing.assert_array_equal(vol.data, ref.data)
    np.testing.assert_allclose(vol.affine, ref.affine)


def test_bivme_guide_points_lie_on_the_stack_slice_planes(bivme):
    vol, gp = bivme["volume"], bivme["gp"]
    assert isinstance(gp, GuidePoints) and gp.time_frame == 0
    endo = gp.of_type("SAX_LV_ENDOCARDIAL")
    assert len(endo) == 233
    k = vol.world_to_index(endo)[:, 0]               # fractional slice index
    dz = vol.spacing[0]
    assert np.max(np.abs(k - np.round(k))) * dz < 0.01  # mm from the nearest slice plane
    assert set(np.round(k).astype(int)) <= set(range(6))
    st = gp.stack("SAX_LV_ENDOCARDIAL")
    assert st.n_slices == 5 and st.meta["slice_ids"] == [6, 5, 4, 3, 2]
    # the axis runs through the mean slice centroid; the origin sits at the apex's height
    assert (st.frame.origin - gp.apex) @ st.frame.axis == pytest.approx(0.0, abs=1e-9)
    centre = np.mean([st.slice_points(j).mean(axis=0) for j in range(5)], axis=0)
    off = st.frame.to_local(centre[None])[0]
    assert np.hypot(off[0], off[1]) < 1e-9
    along = [float(st.frame.to_local(st.slice_points(j))[:, 2].mean()) for j in range(5)]
    assert np.all(np.diff(along) > 0)
    assert (gp.mitral_valve.mean(axis=0) - gp.apex) @ st.frame.axis > 0
