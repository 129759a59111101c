"""A folder of one-slice NIfTI files (dcm2niix of per-slice series) read as one stack."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from heartspline.errors import ReaderError
from heartspline.imaging.readers import read_dicom, read_nifti_slices
from heartspline.imaging.volume import Volume
from heartspline.imaging.writers import write_nifti
from heartspline.io.read import sniff

BIVME = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "bivme-patient1"


def _cine() -> Volume:
    rng = np.random.default_rng(7)
    rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    affine = np.eye(4)
    affine[:3, :3] = rot * [1.4, 1.4, 9.0]
    affine[:3, 3] = [20.0, -35.0, 60.0]
    data = rng.uniform(0, 500, (4, 5, 6, 7)).astype(np.float32)
    return Volume(data, affine, None, 40.0 * np.arange(4), {"world_frame": "RAS"})


def _split(vol: Volume, folder: Path, slices: list[int] | None = None,
           name: str = "series") -> Path:
    """One file per slice, named in no particular order."""
    folder.mkdir(parents=True, exist_ok=True)
    for n, z in enumerate(slices if slices is not None else range(vol.data.shape[-3])):
        affine = vol.affine.copy()
        affine[:3, 3] = (vol.affine @ [0.0, 0.0, z, 1.0])[:3]
        write_nifti(Volume(vol.data[..., z:z + 1, :, :], affine, None, vol.trigger_times_ms,
                           dict(vol.meta)), folder / f"{name}_{(7 * n) % 5:02d}_{z}.nii.gz")
    return folder


def test_slices_stack_back_into_their_cine(tmp_path: Path) -> None:
    vol = _cine()
    folder = _split(vol, tmp_path / "nifti", [3, 0, 4, 1, 2])
    long_axis = Volume(vol.data[:, :, :, 3:4].transpose(0, 3, 2, 1).copy(),  # another plane
                       vol.affine[:, [2, 1, 0, 3]], None, vol.trigger_times_ms,
                       dict(vol.meta))
    write_nifti(long_axis, folder / "la_4ch.nii.gz")
    assert sniff(folder) == "nifti_slices"
    with pytest.warns(UserWarning, match="reading the stack of 5 one-slice files; left out 1 "
                      "file\\(s\\) of other planes or sizes: la_4ch.nii.gz"):
        back = read_nifti_slices(folder)
    np.testing.assert_array_equal(back.data, vol.data)
    np.testing.assert_allclose(back.affine, vol.affine, atol=1e-5)
    np.testing.assert_allclose(back.trigger_times_ms, vol.trigger_times_ms)


def test_a_missing_slice_or_two_stacks_are_refused(tmp_path: Path) -> None:
    vol = _cine()
    with pytest.raises(ReaderError, match="not evenly spaced"):
        read_nifti_slices(_split(vol, tmp_path / "gap", [0, 1, 3, 4]))
    other = Volume(vol.data, vol.affine[:, [0, 2, 1, 3]], None, vol.trigger_times_ms,
                   dict(vol.meta))                            # a second stack, other planes
    folder = _split(other, _split(vol, tmp_path / "two"), name="other")
    with pytest.raises(ReaderError, match="two stacks of 5 one-slice files each"):
        read_nifti_slices(folder)


def test_a_multi_slice_image_beside_makes_it_no_slice_folder(tmp_path: Path) -> None:
    vol = _cine()
    folder = _split(vol, tmp_path / "f")
    write_nifti(vol, folder / "sa.nii.gz")
    assert sniff(folder) is None


def test_bivme_through_dcm2niix_style_files_is_its_dicom_stack(tmp_path: Path) -> None:
    if not BIVME.is_dir():
        pytest.skip(f"real data not found at {BIVME} (../shared/data is not in the repository)")
    from heartspline.imaging.writers import _world_affine

    ref = read_dicom(BIVME / "dicoms")
    ras = Volume(ref.data, _world_affine(ref, "RAS"), None, ref.trigger_times_ms,
                 {"world_frame": "RAS"})
    back = read_nifti_slices(_split(ras, tmp_path / "nifti", [5, 2, 0, 3, 1, 4]))
    np.testing.assert_array_equal(back.data, ref.data)
    np.testing.assert_allclose(back.affine, ras.affine, atol=1e-4)
