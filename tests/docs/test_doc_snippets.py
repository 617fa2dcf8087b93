"""Every ```python block of README.md and docs/*.md runs.

A block preceded by ``<!-- snippet: examples/FILE.py -->`` is an excerpt of that example: the
names it imports the file imports too, its other lines are a contiguous block of the file, and
the example runs (short). Any other block runs as it stands in a fresh folder, after the setup of
:data:`SETUP` when the page's earlier steps wrote files it reads. A new block is tested by
adding it: nothing to register.
"""

from __future__ import annotations

import ast
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: Pages whose blocks another test runs, after the page's own shell steps.
RUN_ELSEWHERE = {"calibrating-with-the-full-model.md": "tests/docs/test_full_model_guide.py"}
DOCS = sorted(p for p in (ROOT / "docs").glob("*.md") if p.name not in RUN_ELSEWHERE)
PAGES = [ROOT / "README.md", *DOCS]
BLOCK = re.compile(r"(?:<!-- snippet: (?P<example>\S+) -->\n)?```python\n(?P<code>.*?)```", re.S)

#: Arguments of the examples the pages excerpt (a short run).
EXAMPLE_ARGS = {"examples/streaming_loop.py": ["1.5"]}


def _ur5_urdf(folder: Path) -> None:
    from adaptkin.model.catalogue import get_robot

    shutil.copy(get_robot("ur5").urdf_path, folder / "ur5.urdf")


def _calibrated_ur5(folder: Path) -> None:
    """What `adaptkin identify ... --out ur5_id` leaves: here a short simulated calibration."""
    _run([sys.executable, "-m", "adaptkin.apps.cli", "simulate", "--robot", "ur5", "--axes",
          "x,y,z", "--duration", "0.3", "--rate", "200", "--no-plots", "--out", "ur5_id"],
         folder)  # fmt: skip


def _study_table(folder: Path) -> None:
    """What `adaptkin study SPEC --out DIR` leaves: here two runs of the smoke study, serially."""
    _run([sys.executable, "-m", "adaptkin.apps.cli", "study",
          str(ROOT / "examples/studies/smoke.toml"), "--out", "DIR", "--serial", "--limit", "2"],
         folder)  # fmt: skip


#: (page, block number on the page) -> what the page's earlier steps leave in the folder.
SETUP = {
    ("docs/studies.md", 0): _study_table,
    ("docs/calibrating-a-physical-arm.md", 1): _calibrated_ur5,
    ("docs/urdf-export.md", 0): _ur5_urdf,
}


def _blocks() -> list[tuple[str, int, str | None, str]]:
    found = []
    for page in PAGES:
        for k, match in enumerate(BLOCK.finditer(page.read_text())):
            name = str(page.relative_to(ROOT))
            found.append((name, k, match.group("example"), match.group("code")))
    return found


def _run(command: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "MPLBACKEND": "Agg"}
    done = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, f"{command}\n{done.stdout[-2000:]}\n{done.stderr[-3000:]}"
    return done


def _imported(code: str) -> set[tuple[str, str]]:
    """(module, name) of every ``from module import name`` / ``import module`` of ``code``."""
    names = set()
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.ImportFrom):
            names.update((node.module or "", alias.name) for alias in node.names)
        elif isinstance(node, ast.Import):
            names.update((alias.name, "") for alias in node.names)
    return names


BLOCKS = _blocks()


def test_the_pages_have_python_blocks() -> None:
    assert len(BLOCKS) >= 5


@pytest.mark.parametrize(("page", "number", "example", "code"), BLOCKS,
                         ids=[f"{b[0]}#{b[1]}" for b in BLOCKS])  # fmt: skip
def test_python_block_runs(page: str, number: int, example: str | None, code: str,
                           tmp_path: Path) -> None:  # fmt: skip
    if "views" in code:
        pytest.importorskip("meshcat")
        if "screenshot" in code and shutil.which("chromium-headless-shell") is None:
            pytest.skip("no chromium-headless-shell (a system package)")
    if example is not None:
        source = (ROOT / example).read_text()
        lines = code.rstrip("\n").split("\n")
        imports = [line for line in lines if line.startswith(("from ", "import "))]
        body = "\n".join(line for line in lines if line not in imports).strip("\n")
        assert _imported("\n".join(imports)) <= _imported(source), imports
        assert body in source, f"{page} block {number} is not an excerpt of {example}"
        _run([sys.executable, str(ROOT / example), *EXAMPLE_ARGS.get(example, [])], tmp_path)
        return
    if (page, number) in SETUP:
        SETUP[(page, number)](tmp_path)
    _run([sys.executable, "-c", code], tmp_path)
