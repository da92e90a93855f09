r"""The camera of a MeshCat scene: a view from the front and above that frames given points.

The camera looks at the scene's centre from the front (-y) side, ``ELEVATION_DEG`` above
the plane of motion, with a vertical field of view of ``FOV_DEG``. How far away it must
be to show every point depends on the window's aspect ratio, which is known only in the
browser, so :func:`framing` reduces the points to the few that can decide that distance
(a :class:`Framing`, small enough to embed in the page), and :func:`camera_distance` is
the formula that the page's script evaluates again at every window size.

For a point at offset p from the target, with the camera at distance d along the unit
vector w (towards the camera), right vector r and up vector u, the point is in view if

.. math::

    |p \cdot u| \le (d - p \cdot w)\, t_v, \qquad |p \cdot r| \le (d - p \cdot w)\, t_h,

with :math:`t_v = \tan(\mathrm{fov}/2)\, Y / (1 + m)` the usable half-height of the view
(a fraction Y of it, the rest kept for the legend, less a margin m) and
:math:`t_h = \tan(\mathrm{fov}/2)\, a / (1 + m)` the half-width at aspect ratio a. So

.. math::

    d = \max_i \max(p_i \cdot w + |p_i \cdot u| / t_v,\;
                     p_i \cdot w + |p_i \cdot r| / t_h):

for each of the two terms, a maximum of lines :math:`a_i + b_i s` in the slope s, which
only the points of the upper convex hull of the pairs :math:`(b_i, a_i)` can attain.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = ["ASPECT", "ELEVATION_DEG", "FOV_DEG", "MARGIN", "Framing", "camera_distance",
           "framing"]

#: Vertical field of view [deg].
FOV_DEG = 40.0
#: Elevation of the camera above the plane of motion [deg].
ELEVATION_DEG = 60.0
#: Azimuth of the camera from the -y axis towards +x [deg].
AZIMUTH_DEG = 0.0
#: Margin around the framed points, as a fraction of the view's half-size.
MARGIN = 0.08
#: Aspect ratio (width / height) of the view before the page knows its window.
ASPECT = 4.0 / 3.0


class Framing(NamedTuple):
    """What the camera distance depends on, for points seen from the camera's direction.

    Attributes:
        target: Centre of the points' bounding box [m], shape (3,): the orbit centre.
        direction: Unit vector from the target towards the camera, shape (3,).
        vertical: Pairs (p.w, |p.u|) [m] of the points that can set the distance through
            the view's height, shape (k, 2).
        horizontal: Pairs (p.w, |p.r|) [m] of those that can set it through its width.
        minimum: Smallest distance [m] (1 m when all points coincide).
    """

    target: np.ndarray
    direction: np.ndarray
    vertical: np.ndarray
    horizontal: np.ndarray
    minimum: float

    def to_json(self) -> dict:
        """The framing as plain lists and numbers, for the page's script."""
        return {"direction": self.direction.tolist(), "vertical": self.vertical.tolist(),
                "horizontal": self.horizontal.tolist(), "minimum": self.minimum,
                "fov_deg": FOV_DEG, "margin": MARGIN}


def _basis() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit vectors towards the camera (w), to the right (r) and up (u) in the view."""
    elevation = math.radians(ELEVATION_DEG)
    azimuth = math.radians(AZIMUTH_DEG)
    w = np.array([math.sin(azimuth) * math.cos(elevation),
                  -math.cos(azimuth) * math.cos(elevation), math.sin(elevation)])
    right = np.cross(-w, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    return w, right, np.cross(right, -w)


def _upper_hull(pairs: np.ndarray) -> np.ndarray:
    """Rows of ``pairs`` (b, a) on their upper convex hull (Andrew's monotone chain).

    For every slope s >= 0, ``max(a + b s)`` over these rows equals the maximum over all.
    """
    pairs = np.unique(pairs, axis=0)  # sorted by b, then a
    hull: list[np.ndarray] = []
    for point in pairs:
        while len(hull) >= 2:
            (b0, a0), (b1, a1) = hull[-2], hull[-1]
            if (b1 - b0) * (point[1] - a0) - (a1 - a0) * (point[0] - b0) >= 0.0:
                hull.pop()  # hull[-1] lies on or below the chord: never the maximum
            else:
                break
        hull.append(point)
    return np.array(hull).reshape(-1, 2)


def framing(points: np.ndarray) -> Framing:
    """The :class:`Framing` of ``points`` [m], shape (m, 3) (none: the origin)."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(points) == 0:
        points = np.zeros((1, 3))
    lo, hi = points.min(axis=0), points.max(axis=0)
    target = (lo + hi) / 2.0
    w, right, up = _basis()
    rel = points - target
    along = rel @ w
    vertical = _upper_hull(np.column_stack([np.abs(rel @ up), along]))[:, ::-1]
    horizontal = _upper_hull(np.column_stack([np.abs(rel @ right), along]))[:, ::-1]
    minimum = 1.0 if np.ptp(points) == 0.0 else 1e-3
    return Framing(target, w, np.ascontiguousarray(vertical),
                   np.ascontiguousarray(horizontal), minimum)


def camera_distance(frame: Framing, aspect: float = ASPECT, usable: float = 1.0) -> float:
    """Distance from the target [m] at which every framed point is in view.

    Args:
        frame: From :func:`framing`.
        aspect: Width / height of the view.
        usable: Fraction of the view's height (centred on the target) the points may use.
    """
    tan_half = math.tan(math.radians(FOV_DEG) / 2.0) / (1.0 + MARGIN)
    per_height = 1.0 / (tan_half * usable)
    per_width = 1.0 / (tan_half * aspect)
    return max(float(np.max(frame.vertical[:, 0] + frame.vertical[:, 1] * per_height)),
               float(np.max(frame.horizontal[:, 0] + frame.horizontal[:, 1] * per_width)),
               frame.minimum)
