"""The self-contained HTML page of a MeshCat scene: viewer, commands, legend and camera.

The page holds MeshCat's viewer script (three.js and the viewer), the scene's commands
as msgpack in base64 (fed to the viewer's ``handle_command_bytearray`` in order, as
MeshCat's server would send them), a legend over the top of the view, and a script that
frames the scene for the window it is shown in: at load and at every resize it computes
the camera distance of :func:`pinfivebar.viz.scene_camera.camera_distance` for the
window's aspect ratio and the height left under the legend, and shifts the view (a
three.js view offset) so that the scene is centred in that free part, until the user
moves the camera.
"""

from __future__ import annotations

import base64
import html
import json
from importlib import resources
from typing import Any, NamedTuple

import numpy as np

from ..exceptions import PinFiveBarError
from .scene_camera import Framing

__all__ = ["LegendEntry", "legend_html", "page"]


class LegendEntry(NamedTuple):
    """One line of the legend: a colour swatch and its text.

    Attributes:
        colour: Swatch colour (0xRRGGBB).
        text: What it names (HTML-escaped here).
        faint: Draw the swatch faint, as the robots of the later runs are.
        swatch: The swatch's character: a line (paths) or a disc (markers).
    """

    colour: int
    text: str
    faint: bool = False
    swatch: str = "&#9473;&#9473;"


def _viewer_js() -> str:
    """MeshCat's bundled viewer script (three.js and the viewer), as text."""
    try:
        source = resources.files("meshcat") / "viewer" / "dist" / "main.min.js"
        text = source.read_text(encoding="utf-8")
    except (ModuleNotFoundError, OSError) as exc:
        raise PinFiveBarError(
            "export_scene needs the MeshCat viewer script meshcat/viewer/dist/main.min.js "
            "from the meshcat package (pip install 'meshcat>=0.3.2,<0.4')") from exc
    # A literal "</script" would end the inline <script> element early.
    return text.replace("</script", "<\\/script")


def _encode(command: Any) -> bytes:
    """Msgpack bytes of a MeshCat command, as MeshCat's ZMQ client sends them."""
    import umsgpack

    return umsgpack.packb(_plain(command.lower()))


def _plain(value: Any) -> Any:
    """Replace numpy scalars by Python numbers so msgpack can pack them."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def legend_html(title: str, entries: list[LegendEntry]) -> str:
    """The legend's HTML: the title in bold, then one line per entry."""
    lines = [f"<b>{html.escape(title)}</b>"]
    for entry in entries:
        style = f"color:#{entry.colour:06x}" + ("; opacity:0.45" if entry.faint else "")
        lines.append(f'<span class="swatch" style="{style}">{entry.swatch}</span> '
                     f"{html.escape(entry.text)}")
    return "<br>\n".join(lines)


_PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#legend {{ position: absolute; left: 10px; top: 8px; max-width: calc(100vw - 270px);
          font: 14px/1.35 sans-serif; color: #222; background: rgba(255, 255, 255, 0.8);
          padding: 4px 8px; border-radius: 3px; }}
#legend .swatch {{ font-weight: bold; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="legend">{legend}</div>
<script>
{viewer_js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var commands = {commands};
for (var i = 0; i < commands.length; i++) {{
  var text = atob(commands[i]);
  var bytes = new Uint8Array(text.length);
  for (var j = 0; j < text.length; j++) {{ bytes[j] = text.charCodeAt(j); }}
  viewer.handle_command_bytearray(bytes);
}}
</script>
<script>
// Frame the scene in the part of the window under the legend, at any aspect ratio:
// pinfivebar.viz.scene_camera.camera_distance, evaluated for this window.
(function () {{
  var framing = {framing};
  var legend = document.getElementById("legend");
  var moved = false;
  viewer.controls.addEventListener("start", function () {{ moved = true; }});
  var resize = viewer.set_3d_pane_size.bind(viewer);
  function frame() {{
    var camera = viewer.camera;
    var width = viewer.dom_element.offsetWidth, height = window.innerHeight;
    if (!(width > 0 && height > 0)) {{ return; }}
    var reserved = Math.min(legend.getBoundingClientRect().bottom + 6, 0.5 * height);
    // The view is the top part of a taller one centred under the legend.
    camera.aspect = width / (height + reserved);
    camera.setViewOffset(width, height + reserved, 0, 0, width, height);
    camera.updateProjectionMatrix();
    if (!moved) {{
      var tanHalf = Math.tan(camera.fov * Math.PI / 360) / (1 + framing.margin);
      var perHeight = (height + reserved) / (tanHalf * (height - reserved));
      var perWidth = 1 / (tanHalf * camera.aspect);
      var d = framing.minimum;
      framing.vertical.forEach(function (p) {{ d = Math.max(d, p[0] + p[1] * perHeight); }});
      framing.horizontal.forEach(function (p) {{ d = Math.max(d, p[0] + p[1] * perWidth); }});
      var w = framing.direction;  // the camera's frame is y-up: world (x, y, z) -> (x, z, -y)
      camera.position.set(d * w[0], d * w[2], -d * w[1]);
      viewer.controls.update();
    }}
    viewer.set_dirty();
  }}
  viewer.set_3d_pane_size = function (w, h) {{ resize(w, h); frame(); }};
  viewer.set_3d_pane_size();
}})();
</script>
</body>
</html>
"""


def page(commands: list[Any], title: str, legend: str, frame: Framing) -> str:
    """The HTML page of a scene.

    Args:
        commands: MeshCat commands, in order.
        title: Page title (escaped here).
        legend: Legend HTML (from :func:`legend_html`).
        frame: The framing of the scene, for the camera script.
    """
    encoded = [base64.b64encode(_encode(c)).decode("ascii") for c in commands]
    return _PAGE.format(title=html.escape(title), legend=legend, viewer_js=_viewer_js(),
                        commands=json.dumps(encoded), framing=json.dumps(frame.to_json()))
