"""CartesianModel: x, y and z each splined over the same basis (the paper's eq. 4)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from heartspline._typing import FloatArray
from heartspline.models.base import Components, ModelBase

__all__ = ["CartesianModel"]


@dataclass(frozen=True)
class CartesianModel(ModelBase):
    """A surface whose control net holds Cartesian points in the long-axis frame.

    ``surface.control_points`` has shape (nu, nv, 3): local (x', y', z') mm; a closed
    model has ``periodic_u`` and its v = 0 row collapsed to the apex point.
    """

    kind: ClassVar[str] = "cartesian"

    def _to_local(self, values: FloatArray, u: FloatArray, v: FloatArray) -> Components:
        return values[0], values[1], values[2]

    def _local_derivatives(self, values: FloatArray, du: FloatArray, dv: FloatArray,
                           u: FloatArray, v: FloatArray) -> tuple[Components, Components]:
        return (du[0], du[1], du[2]), (dv[0], dv[1], dv[2])
