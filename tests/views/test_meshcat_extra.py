"""Without meshcat the core and the CLI work, and asking for a view names the extra."""

from __future__ import annotations

import importlib
import subprocess
import sys
from pathlib import Path

import pytest

from adaptkin.exceptions import MissingExtra


def test_viewer_without_meshcat_raises_missing_extra(monkeypatch, paper_run):
    experiment, result = paper_run
    for name in [m for m in sys.modules if m == "meshcat" or m.startswith("meshcat.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "meshcat", None)
    import adaptkin.views.html_recording as html_recording

    html_recording = importlib.reload(html_recording)
    with pytest.raises(MissingExtra) as info:
        html_recording.write_html(
            result, experiment.nominal, experiment.true_robot, experiment.parameters, "x.html"
        )
    assert info.value.extra == "viewer"
    assert "adaptkin[viewer]" in str(info.value)


def test_core_and_cli_do_not_import_meshcat(tmp_path):
    code = (
        "import sys; sys.modules['meshcat'] = None\n"
        "import adaptkin, adaptkin.apps.cli, adaptkin.sim.experiment\n"
        "import adaptkin.views\n"
        "from adaptkin.apps.cli import main\n"
        "main(['paper', '--duration', '0.2', '--rate', '200', '--no-plots',"
        f" '--out', r'{tmp_path}'], standalone_mode=False)\n"
        "assert sys.modules['meshcat'] is None\n"
    )
    src = Path(__file__).resolve().parents[2] / "src"
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(src), "PATH": "/usr/bin:/bin"},
    )
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "run.npz").is_file()


def test_cli_view_without_meshcat_names_the_extra(tmp_path):
    code = (
        "import sys; sys.modules['meshcat'] = None\n"
        "from adaptkin.apps.cli import main\n"
        "main(['paper', '--duration', '0.2', '--rate', '200', '--no-plots',"
        f" '--out', r'{tmp_path}', '--html', r'{tmp_path / 's.html'}'])\n"
    )
    src = Path(__file__).resolve().parents[2] / "src"
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(src), "PATH": "/usr/bin:/bin"},
    )
    assert done.returncode != 0
    assert not (tmp_path / "run.npz").exists()  # failed before simulating
    assert "MissingExtra" in done.stderr and "adaptkin[viewer]" in done.stderr
