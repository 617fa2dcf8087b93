"""The legend, time and error scale drawn over a recorded scene (HTML, no Meshcat object).

Meshcat has no text; the self-contained page of :mod:`adaptkin.views.html_recording` gets a
fixed ``<div>`` over the canvas instead (:func:`overlay_html`): a legend of the scene's colours
(true arm, estimated ghost, desired and measured paths), the ghost's error scale when it is not
1, and the simulated time ``t = t_0 + tau`` [s], where ``tau`` is the animation's time as the
viewer's animator reports it (the largest time of its clip actions, refreshed every 100 ms); a
page opened paused shows the still pose's time instead until the animation plays.
"""

from __future__ import annotations

import html

__all__ = ["overlay_html"]


def _swatch(color: int, label: str) -> str:
    return (
        f'<div><span style="display:inline-block;width:12px;height:12px;margin-right:6px;'
        f'background:#{color:06x};border-radius:2px"></span>{html.escape(label)}</div>'
    )


def overlay_html(
    entries: list[tuple[int, str]],
    start_time: float,
    still_time: float,
    play: bool,
    error_scale: float = 1.0,
) -> str:
    """The overlay's markup and script.

    Args:
        entries: ``(0xRRGGBB, label)`` per legend line.
        start_time: Simulated time [s] of the animation's first frame.
        still_time: Time [s] of the pose shown before the animation plays.
        play: Whether the page starts the animation (else the still time is shown first).
        error_scale: The ghost's error scale, said in the legend when not 1.

    Returns:
        An HTML fragment (a ``<div id="adaptkin-overlay">`` and a ``<script>``).
    """
    lines = "".join(_swatch(color, label) for color, label in entries)
    if error_scale != 1.0:
        lines += (
            '<div style="margin-top:4px"><b>ghost error &times; '
            f"{error_scale:g}</b> (estimate &minus; truth drawn {error_scale:g} times larger)</div>"
        )
    still = "null" if play else repr(float(still_time))
    return (
        '<div id="adaptkin-overlay" style="position:fixed;left:10px;top:10px;z-index:10;'
        "padding:6px 10px;background:rgba(255,255,255,0.85);border-radius:4px;"
        'font:13px sans-serif;color:#222">' + lines
        + '<div id="adaptkin-time" style="margin-top:4px;font-weight:bold">t = '
        + f"{(start_time if play else still_time):.2f} s</div></div>\n<script>\n"
        f"(function() {{ var t0 = {float(start_time)!r}, still = {still};\n"
        "  setInterval(function() {\n"
        "    var a = viewer.animator, tau = 0;\n"
        "    a.actions.forEach(function(x) { tau = Math.max(tau, x.time); });\n"
        "    var t = (still !== null && !a.playing && tau === 0) ? still : t0 + tau;\n"
        '    document.getElementById("adaptkin-time").textContent = "t = " + t.toFixed(2) + " s";\n'
        "  }, 100); })();\n</script>\n"
    )  # fmt: skip
