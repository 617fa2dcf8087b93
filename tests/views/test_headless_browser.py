"""The headless-browser screenshot's handling of a browser that hangs: a fake browser (a shell
script) that sleeps, or hangs once and then writes the image."""

from __future__ import annotations

import stat
from pathlib import Path

import pytest

from adaptkin.exceptions import AdaptkinError
from adaptkin.views import headless_browser


def fake_browser(folder: Path, hang_first: int) -> Path:
    """A 'browser' that sleeps (with a child process, as Chromium has) on its first
    ``hang_first`` runs, then writes the PNG its ``--screenshot=`` names; it counts its runs."""
    script = folder / "browser.sh"
    script.write_text(f"""#!/bin/sh
count=$(cat {folder}/runs 2>/dev/null || echo 0)
count=$((count + 1))
echo $count > {folder}/runs
if [ $count -le {hang_first} ]; then
    sleep 60 &
    wait
fi
for arg in "$@"; do
    case "$arg" in --screenshot=*) printf 'png' > "${{arg#--screenshot=}}" ;; esac
done
""")
    script.chmod(script.stat().st_mode | stat.S_IEXEC)
    return script


def test_a_browser_that_hangs_once_is_run_again(tmp_path, monkeypatch):
    monkeypatch.setattr(headless_browser, "TIMEOUT", 1.0)
    page = tmp_path / "page.html"
    page.write_text("<html></html>")
    exe = fake_browser(tmp_path, hang_first=1)
    out = headless_browser.screenshot(page, tmp_path / "shot.png", browser=str(exe))
    assert out.read_text() == "png"
    assert (tmp_path / "runs").read_text().strip() == "2"


def test_a_browser_that_always_hangs_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setattr(headless_browser, "TIMEOUT", 1.0)
    page = tmp_path / "page.html"
    page.write_text("<html></html>")
    exe = fake_browser(tmp_path, hang_first=99)
    with pytest.raises(AdaptkinError, match="did not finish within 1 s, 2 times"):
        headless_browser.screenshot(page, tmp_path / "shot.png", browser=str(exe))
    assert (tmp_path / "runs").read_text().strip() == "2"
