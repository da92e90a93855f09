"""The scene camera frames its points: checked with a pinhole projection written here.

A camera at ``target + d w`` looking at the target, with the world's z up, projects a
point to normalised coordinates (x, y) = (p.r / (z t a), p.u / (z t)), z its depth and
t = tan(fov / 2). At the distance :func:`camera_distance` returns, every point must lie
inside the view less its margin (and the part kept for the legend), and one must touch
that edge: nearer would cut a point off, farther would waste the view.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinfivebar.viz.scene_camera import FOV_DEG, MARGIN, camera_distance, framing


def projection(points: np.ndarray, target: np.ndarray, eye: np.ndarray, aspect: float
               ) -> np.ndarray:
    """Normalised view coordinates (x, y) of points seen from ``eye`` towards ``target``."""
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rel = points - eye
    depth = rel @ forward
    assert np.all(depth > 0.0), "a point is behind the camera"
    t = math.tan(math.radians(FOV_DEG) / 2.0)
    return np.column_stack([rel @ right / (depth * t * aspect), rel @ up / (depth * t)])


@pytest.mark.parametrize("aspect", [0.5, 600 / 900, 4 / 3, 1280 / 800, 3.0])
@pytest.mark.parametrize("usable", [1.0, 0.6])
@pytest.mark.parametrize("shape", ["cloud", "flat", "line"])
def test_camera_distance_frames_every_point_tightly(rng, aspect, usable, shape):
    points = rng.normal(size=(2000, 3)) * [0.3, 0.2, 0.02] + [0.1, 0.2, 0.0]
    if shape == "flat":
        points[:, 2] = 0.01
    elif shape == "line":
        points = np.outer(rng.uniform(-1, 1, 500), [0.3, 0.1, 0.0]) + [0.1, 0.2, 0.0]
    frame = framing(points)
    assert len(frame.vertical) + len(frame.horizontal) < 200  # a few points, for the page
    d = camera_distance(frame, aspect, usable)
    xy = projection(points, frame.target, frame.target + d * frame.direction, aspect)
    limits = np.array([1.0, usable]) / (1.0 + MARGIN)
    worst = np.max(np.abs(xy) / limits)
    assert worst == pytest.approx(1.0, abs=1e-9)


def test_camera_looks_down_from_the_front():
    frame = framing(np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.0]]))
    np.testing.assert_allclose(frame.target, [0.5, 0.5, 0.0])
    w = frame.direction  # towards the camera: in front (-y) and above, 60 deg up
    assert w[0] == pytest.approx(0.0) and w[1] < 0.0
    assert math.degrees(math.asin(w[2])) == pytest.approx(60.0)


def test_a_single_point_is_seen_from_a_metre():
    frame = framing(np.ones((3, 3)))
    assert camera_distance(frame) == 1.0
    assert camera_distance(framing(np.zeros((0, 3)))) == 1.0
