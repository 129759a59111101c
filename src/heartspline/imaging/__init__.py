"""Images: the Volume value, readers, filters, segmentation and edge extraction."""

from heartspline.imaging.volume import Volume

__all__ = ["Volume"]

from heartspline.imaging.extract import extract
from heartspline.imaging.labels import (
    extract_label_structures,
    extract_labels,
    identify_labels,
)

__all__ += ["extract", "extract_label_structures", "extract_labels", "identify_labels"]
