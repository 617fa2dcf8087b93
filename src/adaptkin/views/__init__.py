"""Views of a run: Meshcat scenes of the true arm and its estimate, and the paper's figures.

Modules, from the bottom up:

- :mod:`~adaptkin.views.meshcat_extra`: :func:`require_meshcat`, the lazy import of the
  optional ``viewer`` extra;
- :mod:`~adaptkin.views.arm_drawing`: :class:`ArmDrawing`, one arm drawn from its URDF meshes
  or, without meshes, as a skeleton from its kinematics;
- :mod:`~adaptkin.views.comparison_scene`: :class:`ComparisonScene`, the true arm and the
  estimated ghost at the same configuration, with the end-effector paths and the camera;
- :mod:`~adaptkin.views.run_animation`: :func:`animation`, a finished run as a meshcat animation
  in which the ghost follows ``phi_hat(t)``, and ``draw_run``, the whole scene of a run;
- :mod:`~adaptkin.views.html_recording`: :func:`static_html` and :func:`write_html`, a run
  recorded into one self-contained HTML file without a server;
- :mod:`~adaptkin.views.live`: :func:`show` and :class:`LiveView`, a live Meshcat server of a
  finished run or during one;
- :mod:`~adaptkin.views.headless_browser`: :func:`find_browser` and :func:`screenshot`, a PNG
  of the HTML from headless Chromium;
- :mod:`~adaptkin.views.plots`: :func:`plot_run`, the paper's figures (matplotlib).

Importing this package imports neither meshcat nor matplotlib: each is imported inside the
functions that need it, and a missing meshcat raises :class:`~adaptkin.exceptions.MissingExtra`.
"""

from adaptkin.views.arm_drawing import ArmDrawing
from adaptkin.views.comparison_scene import GHOST_COLOR, GHOST_OPACITY, ComparisonScene
from adaptkin.views.headless_browser import find_browser, screenshot
from adaptkin.views.html_recording import static_html, write_html
from adaptkin.views.live import LiveView, show
from adaptkin.views.meshcat_extra import require_meshcat
from adaptkin.views.plots import plot_run
from adaptkin.views.run_animation import animation

__all__ = [
    "GHOST_COLOR",
    "GHOST_OPACITY",
    "ArmDrawing",
    "ComparisonScene",
    "LiveView",
    "animation",
    "find_browser",
    "plot_run",
    "require_meshcat",
    "screenshot",
    "show",
    "static_html",
    "write_html",
]
