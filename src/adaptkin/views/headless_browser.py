"""PNG screenshots of a static HTML scene in headless Chromium with software WebGL.

Chromium is a system package (Debian: ``apt-get install chromium-headless-shell``), not a pip
extra: :func:`find_browser` looks for it on ``PATH`` and :func:`screenshot` raises
:class:`~adaptkin.exceptions.MissingExtra` without it. WebGL runs on SwiftShader (no GPU needed).
"""

from __future__ import annotations

from pathlib import Path

from adaptkin.exceptions import AdaptkinError, MissingExtra

__all__ = ["BROWSERS", "find_browser", "screenshot"]

#: Executable names tried by :func:`find_browser`, in order.
BROWSERS = ("chromium-headless-shell", "chromium", "chromium-browser", "google-chrome")


def find_browser() -> str | None:
    """Path of a Chromium that can take headless screenshots (the first of :data:`BROWSERS`).

    Returns:
        The executable's path, or None when none is on ``PATH``.
    """
    import shutil

    for name in BROWSERS:
        found = shutil.which(name)
        if found:
            return found
    return None


def screenshot(
    html_path: str | Path,
    png_path: str | Path,
    size: tuple[int, int] = (1000, 800),
    wait_ms: int = 15000,
    browser: str | None = None,
) -> Path:
    """Render an HTML file in headless Chromium (software WebGL) and save a PNG.

    Args:
        html_path: The page, e.g. from :func:`~adaptkin.views.html_recording.write_html`.
        png_path: The image to write (folders created).
        size: Window width and height [px].
        wait_ms: Chromium's *virtual* time budget [ms]: the page's timers and animation run
            that long before the shot, in much less wall-clock time.
        browser: The Chromium executable; None: :func:`find_browser`.

    Returns:
        ``png_path``, resolved.

    Raises:
        MissingExtra: No Chromium found (Debian: ``apt-get install chromium-headless-shell``).
        AdaptkinError: The browser failed or wrote no image.
    """
    import subprocess
    import tempfile

    exe = browser or find_browser()
    if exe is None:
        raise MissingExtra("Screenshots", "viewer", "chromium-headless-shell (a system package)")
    html_path, png_path = Path(html_path).resolve(), Path(png_path).resolve()
    png_path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as profile:
        command = [
            exe,
            "--headless",
            "--no-sandbox",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--disable-background-networking",
            "--disable-component-update",
            "--no-first-run",
            f"--user-data-dir={profile}",
            f"--window-size={size[0]},{size[1]}",
            f"--virtual-time-budget={wait_ms}",
            f"--screenshot={png_path}",
            html_path.as_uri(),
        ]
        for attempt in range(1, ATTEMPTS + 1):
            try:
                returncode, stderr = _run_group(command, TIMEOUT)
                break
            except subprocess.TimeoutExpired:
                if attempt == ATTEMPTS:
                    raise AdaptkinError(
                        f"{exe} did not finish within {TIMEOUT:.0f} s, {ATTEMPTS} times: the "
                        "headless browser hung (its whole process group was killed)"
                    ) from None
    if returncode != 0 or not png_path.is_file():
        raise AdaptkinError(f"{exe} failed ({returncode}): {stderr[-500:]}")
    return png_path


#: Wall-clock limit of one browser run [s], and how many runs a screenshot tries: a software-GL
#: Chromium can hang (one test-suite run failed after 332 s, probably so; a normal run of the
#: suite's pages takes seconds), and one more run costs less than a failed suite.
TIMEOUT, ATTEMPTS = 120.0, 2


def _run_group(command: list[str], timeout: float) -> tuple[int, str]:
    """Run ``command`` in its own process group; on a timeout kill the whole group (Chromium's
    renderer and GPU processes too) and raise :class:`subprocess.TimeoutExpired`."""
    import os
    import signal
    import subprocess

    process = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    try:
        _, stderr = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.communicate()
        raise
    return process.returncode, stderr
