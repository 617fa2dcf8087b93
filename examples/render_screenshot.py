"""Render the paper's scene (true arm, orange ghost, paths, legend) to a PNG file.

Run: ``python examples/render_screenshot.py OUT.png [--time 0.05]`` (the README's image:
``python examples/render_screenshot.py docs/images/paper_scene.png``).
Simulates 5 s of the paper's case at 1 kHz, writes the static HTML (paused at ``--time`` [s], when
the estimated link lengths are still visibly wrong) and screenshots it in headless Chromium
(Debian: ``apt-get install chromium-headless-shell``).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from adaptkin.sim.presets import paper_experiment
from adaptkin.views import screenshot, write_html


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="the PNG to write")
    parser.add_argument("--time", type=float, default=0.05, help="pose shown [s]")
    parser.add_argument("--duration", type=float, default=5.0, help="[s]")
    args = parser.parse_args()
    experiment = paper_experiment(duration=args.duration)
    result = experiment.run()
    with tempfile.TemporaryDirectory() as folder:
        html = write_html(
            result,
            experiment.nominal,
            experiment.true_robot,
            experiment.parameters,
            Path(folder) / "paper_scene.html",
            play=False,
            still_time=args.time,
        )
        screenshot(html, args.out, wait_ms=5000)
    k = result.at(args.time)
    print(f"wrote {args.out}: t = {result.t[k]:.3f} s, phi_hat = {result.phi_hat[k].round(3)} m")


if __name__ == "__main__":
    main()
