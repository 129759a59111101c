"""Enhanced multi-frame DICOM (one file, every frame described by functional groups).

Each case merges a classic single-frame series into enhanced files with this file's own
construction of PS3.3 C.7.6.16 (shared PlaneOrientation and PixelMeasures, per-frame
PlanePosition, CardiacSynchronization and PixelValueTransformation) and reads both: the
volumes must be equal.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from heartspline.errors import ReaderError
from heartspline.imaging.readers import read_dicom
from heartspline.imaging.volume import Volume
from heartspline.imaging.writers import write_dicom_series

SB_IMAGES = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / \
    "sunnybrook-SC-HF-I-1" / "images"

_PER_IMAGE = ("PixelData", "ImagePositionPatient", "ImageOrientationPatient", "PixelSpacing",
              "SliceThickness", "TriggerTime", "InstanceNumber", "RescaleSlope",
              "RescaleIntercept", "SOPInstanceUID", "SliceLocation")


def _item(**values: object):  # type: ignore[no-untyped-def]
    from pydicom.dataset import Dataset

    d = Dataset()
    for k, v in values.items():
        setattr(d, k, v)
    return d


def _enhance(files: list[Path], out: Path, trigger: bool = True) -> Path:
    """One Enhanced MR file holding ``files`` as its frames, in the order given.

    With ``trigger`` False the phases are told by FrameContent's TemporalPositionIndex
    (the rank of the file's TriggerTime) instead of CardiacSynchronization.
    """
    import pydicom
    from pydicom.dataset import Dataset, FileMetaDataset
    from pydicom.sequence import Sequence
    from pydicom.uid import ExplicitVRLittleEndian, generate_uid

    dss = [pydicom.dcmread(f) for f in files]
    times = sorted({float(d.get("TriggerTime", 0)) for d in dss})
    first = dss[0]
    ds = Dataset()
    for elem in first:
        if elem.keyword not in _PER_IMAGE:
            ds.add(elem)
    ds.SOPClassUID, ds.SOPInstanceUID = "1.2.840.10008.5.1.4.1.1.4.1", generate_uid()
    ds.NumberOfFrames = len(dss)
    ds.SharedFunctionalGroupsSequence = Sequence([_item(
        PlaneOrientationSequence=Sequence([_item(
            ImageOrientationPatient=first.ImageOrientationPatient)]),
        PixelMeasuresSequence=Sequence([_item(PixelSpacing=first.PixelSpacing,
                                              SliceThickness=first.get("SliceThickness", 1))]))])
    per = []
    for d in dss:
        groups = {
            "PlanePositionSequence": Sequence([_item(
                ImagePositionPatient=d.ImagePositionPatient)]),
            "PixelValueTransformationSequence": Sequence([_item(
                RescaleSlope=d.get("RescaleSlope", 1),
                RescaleIntercept=d.get("RescaleIntercept", 0), RescaleType="US")]),
            "FrameContentSequence": Sequence([_item(
                FrameAcquisitionNumber=1,
                TemporalPositionIndex=1 + times.index(float(d.get("TriggerTime", 0))))])}
        if trigger:
            groups["CardiacSynchronizationSequence"] = Sequence([_item(
                NominalCardiacTriggerDelayTime=d.get("TriggerTime", 0))])
        per.append(_item(**groups))
    ds.PerFrameFunctionalGroupsSequence = Sequence(per)
    ds.PixelData = np.stack([d.pixel_array for d in dss]).astype(
        first.pixel_array.dtype).tobytes()
    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID, meta.MediaStorageSOPInstanceUID = ds.SOPClassUID, \
        ds.SOPInstanceUID
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    ds.file_meta = meta
    out.parent.mkdir(parents=True, exist_ok=True)
    ds.save_as(out, enforce_file_format=True)
    return out


def _same(a: Volume, b: Volume) -> None:
    np.testing.assert_array_equal(a.data, b.data)
    np.testing.assert_allclose(a.affine, b.affine, atol=1e-9)
    if b.trigger_times_ms is not None:
        assert a.trigger_times_ms is not None
        np.testing.assert_allclose(a.trigger_times_ms, b.trigger_times_ms)


@pytest.fixture()
def classic(tmp_path: Path) -> Path:
    """An oblique MR cine, 4 phases x 5 slices, each image with its own rescale."""
    import pydicom

    rng = np.random.default_rng(4)
    rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    affine = np.eye(4)
    affine[:3, :3] = rot * [1.25, 1.25, 8.0]
    affine[:3, 3] = [-40.0, 12.5, 90.0]
    data = rng.uniform(0, 900, (4, 5, 6, 7)).astype(np.float32)
    folder = write_dicom_series(Volume(data, affine, None, 35.0 * np.arange(4)),
                                tmp_path / "classic", modality="MR")
    for k, f in enumerate(sorted(folder.glob("*.dcm"))):
        ds = pydicom.dcmread(f)
        ds.RescaleSlope, ds.RescaleIntercept = 0.5 + 0.25 * k, -3.0 * k   # per image
        ds.save_as(f)
    return folder


def test_one_enhanced_file_reads_as_its_classic_series(classic: Path, tmp_path: Path) -> None:
    files = sorted(classic.glob("*.dcm"))
    shuffled = [files[i] for i in np.random.default_rng(1).permutation(len(files))]
    enhanced = _enhance(shuffled, tmp_path / "enhanced" / "cine.dcm")
    _same(read_dicom(enhanced), read_dicom(classic))
    _same(read_dicom(enhanced.parent), read_dicom(classic))


def test_phases_ordered_by_temporal_index_without_trigger_times(classic: Path,
                                                                 tmp_path: Path) -> None:
    files = sorted(classic.glob("*.dcm"))
    shuffled = [files[i] for i in np.random.default_rng(2).permutation(len(files))]
    vol = read_dicom(_enhance(shuffled, tmp_path / "enhanced" / "cine.dcm", trigger=False))
    ref = read_dicom(classic)
    np.testing.assert_array_equal(vol.data, ref.data)
    assert vol.trigger_times_ms is None                 # the file gives no time


def test_damaged_enhanced_files_are_skipped_with_their_reason(classic: Path,
                                                              tmp_path: Path) -> None:
    import pydicom

    files = sorted(classic.glob("*.dcm"))
    short = _enhance(files, tmp_path / "bad" / "short.dcm")
    ds = pydicom.dcmread(short)
    ds.NumberOfFrames = len(files) + 3                  # frames the groups do not describe
    ds.save_as(short)
    plain = _enhance(files, tmp_path / "bad" / "noplane.dcm")
    ds = pydicom.dcmread(plain)
    for frame in ds.PerFrameFunctionalGroupsSequence:
        del frame.PlanePositionSequence
    ds.save_as(plain)
    with pytest.raises(ReaderError, match="no readable DICOM image") as err:
        read_dicom(tmp_path / "bad")
    text = str(err.value)
    assert "noplane.dcm (its frames lack ImagePositionPatient (expected in the shared or " \
        "per-frame functional groups: PlanePositionSequence" in text
    assert f"of {len(files) + 3} frames (NumberOfFrames) describes {len(files)}" in text


def test_a_series_split_over_several_enhanced_files(classic: Path, tmp_path: Path) -> None:
    files = sorted(classic.glob("*.dcm"))
    _enhance(files[::2], tmp_path / "enhanced" / "a.dcm")
    _enhance(files[1::2], tmp_path / "enhanced" / "b.dcm")
    _same(read_dicom(tmp_path / "enhanced"), read_dicom(classic))


def test_a_segmentation_object_is_skipped_with_what_to_give(classic: Path) -> None:
    import pydicom

    seg = pydicom.dcmread(next(classic.glob("*.dcm")))
    seg.Modality, seg.SeriesInstanceUID = "SEG", "1.2.826.0.1.3680043.8.498.9"
    seg.save_as(classic / "segmentation.dcm")
    with pytest.warns(UserWarning, match="segmentation.dcm \\(a DICOM SEG segmentation: "
                      "give it as a label map instead \\(3D Slicer saves it as .seg.nrrd"):
        assert read_dicom(classic).data.shape == (4, 5, 6, 7)


def test_sunnybrook_as_one_enhanced_file_is_the_same_cine(tmp_path: Path) -> None:
    if not SB_IMAGES.is_dir():
        pytest.skip(f"real data not found at {SB_IMAGES} (../shared/data is not in the repository)")
    files = sorted(SB_IMAGES.glob("*.dcm"))   # frames in acquisition order: the slice order
    with pytest.warns(UserWarning):           # follows it (the anonymised UIDs break a VR rule)
        enhanced = _enhance(files, tmp_path / "sb" / "cine.dcm")
    vol = read_dicom(enhanced)
    assert vol.data.shape == (20, 12, 256, 256)
    _same(vol, read_dicom(SB_IMAGES))
