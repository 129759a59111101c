r"""RadialModel: an explicit star-shaped surface r(theta, z), periodic in theta."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from heartspline._typing import FloatArray
from heartspline.models.base import Components, ModelBase

__all__ = ["RadialModel"]

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class RadialModel(ModelBase):
    r"""Radius as a spline over angle and height: :math:`r(\theta, z)`.

    ``surface`` is a scalar (d = 1) spline periodic in u, with
    :math:`\theta = 2 \pi u` and :math:`z = z_a + H v^2`, where ``z_apex`` :math:`z_a`
    and ``height`` :math:`H` are in the long-axis frame. The square root
    :math:`v = \sqrt{(z - z_a)/H}` is the natural height parameter of a rounded apex:
    near the pole :math:`r \propto \sqrt{z - z_a}`, which is linear in v, so the spline
    needs no infinite slope there. The v = 0 row of the net is 0 (the apex pole).
    """

    z_apex: float = 0.0
    height: float = 1.0

    kind: ClassVar[str] = "radial"

    def _to_local(self, values: FloatArray, u: FloatArray, v: FloatArray) -> Components:
        r = values[0]
        t = TWO_PI * u
        return r * np.cos(t), r * np.sin(t), self.z_apex + self.height * v * v

    def _local_derivatives(self, values: FloatArray, du: FloatArray, dv: FloatArray,
                           u: FloatArray, v: FloatArray) -> tuple[Components, Components]:
        r = values[0]
        t = TWO_PI * u
        c, s = np.cos(t), np.sin(t)
        xu = (du[0] * c - r * s * TWO_PI, du[0] * s + r * c * TWO_PI, np.zeros_like(r))
        return xu, (dv[0] * c, dv[0] * s, 2.0 * self.height * v)

    def to_dict(self) -> dict[str, Any]:  # noqa: D102
        d = super().to_dict()
        d["z_apex"] = float(self.z_apex)
        d["height"] = float(self.height)
        return d
