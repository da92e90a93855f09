"""Render exported scenes in headless Chromium and find colours in the screenshots.

Shared by the scene tests. MeshCat's WebGL renders in headless Chromium with software GL
(``--disable-gpu``); the profile is a fresh temporary folder and the network is off, so
a page that needed anything but its own file would show nothing.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from pinfivebar.model.description import COLOURS


def find_chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        found = shutil.which(name)
        if found:
            return found
    return None


def screenshot(html: Path, png: Path, size: tuple[int, int] = (1024, 768),
               timeout: float = 90.0, virtual_time_ms: int = 3000) -> None:
    """Render ``html`` in headless Chromium (software WebGL, no network) to ``png``.

    Args:
        html: The page.
        png: The screenshot to write.
        size: Window width and height [px].
        timeout: Longest wait for Chromium [s].
        virtual_time_ms: Virtual time the page runs before the screenshot [ms] (the
            animation's clock).

    Raises:
        AssertionError: If Chromium fails or writes no screenshot in ``timeout`` [s].
    """
    chromium = find_chromium()
    with tempfile.TemporaryDirectory(prefix="pinfivebar-chromium-",
                                     ignore_cleanup_errors=True) as profile:
        args = [chromium, "--headless", "--no-sandbox", "--disable-gpu",
                "--disable-background-networking", "--disable-component-update",
                "--disable-sync", "--no-first-run", "--host-resolver-rules=MAP * ~NOTFOUND",
                f"--user-data-dir={profile}", f"--window-size={size[0]},{size[1]}",
                f"--virtual-time-budget={virtual_time_ms}", f"--screenshot={png}",
                html.resolve().as_uri()]
        proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                start_new_session=True)
        try:
            output, _ = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            pytest.fail(f"chromium did not finish in {timeout} s")
        finally:
            try:  # Chromium and the helper processes it started, by their group id.
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait()
    assert png.is_file(), f"chromium wrote no screenshot:\n{output.decode(errors='replace')}"


def read_image(png: Path) -> tuple[np.ndarray, np.ndarray]:
    """The image (rows, cols, 3) in [0, 1] and its HSV values."""
    import matplotlib.colors as mcolors
    import matplotlib.image as mimage

    image = mimage.imread(png)[..., :3]
    return image, mcolors.rgb_to_hsv(image)


def hue_mask(hsv: np.ndarray, rgb: tuple[float, float, float], tolerance_deg: float = 12.0,
             saturation: float = 0.35) -> np.ndarray:
    """Pixels of the hue of ``rgb`` (within ``tolerance_deg``), saturated and not dark.

    Lighting changes a surface's brightness, not its hue.
    """
    import matplotlib.colors as mcolors

    hue = mcolors.rgb_to_hsv(np.asarray(rgb, dtype=float))[0]
    distance = np.abs((hsv[..., 0] - hue + 0.5) % 1.0 - 0.5)
    return (hsv[..., 1] > saturation) & (hsv[..., 2] > 0.25) & (distance < tolerance_deg / 360)


def chain_masks(png: Path) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Pixels of each chain's link hues (within 12 degrees), and the image.

    The left chain is blue, the right one orange; the image is (rows, cols, 3) in [0, 1].
    """
    image, hsv = read_image(png)
    masks = {}
    for side in ("left", "right"):
        masks[side] = (hue_mask(hsv, COLOURS[f"proximal_{side}"][:3])
                       | hue_mask(hsv, COLOURS[f"distal_{side}"][:3]))
    return masks, image
