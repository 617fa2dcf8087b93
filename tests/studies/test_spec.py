"""Study specs: TOML to runs, seeded draws, and validation errors that name the bad key."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from adaptkin.exceptions import InvalidArgument, MissingExtra
from adaptkin.sim.presets import robot_path
from adaptkin.studies.run_spec import RunSpec
from adaptkin.studies.spec import StudySpec, load_spec

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "studies"


def base(**tables: object) -> dict[str, object]:
    data: dict[str, object] = {"arms": [{"name": "ur5", "robot": "ur5", "axes": "x,y,z,rx,ry,rz"}]}
    data.update(tables)
    return data


def test_runs_are_arms_times_grid_times_draws_with_seeded_draws() -> None:
    data = base(
        study={"draws": 3, "seed": 4},
        defaults={"duration": 1.0},
        grid={"estimator": ["sum", "stack"], "noise_std": [0.0, 1e-4]},
        random={"perturb": {"uniform": [0.001, 0.01]}, "seed": {"integers": [0, 100]}},
    )
    paper = {"name": "paper", "urdf": str(robot_path("planar_2link")), "axes": "x,y"}
    data["arms"].append(paper)  # type: ignore[attr-defined]
    spec = StudySpec.from_dict(data)
    runs = spec.runs()
    assert len(runs) == 2 * 4 * 3
    assert {r.arm for r in runs} == {"ur5", "paper"}
    assert all(r.duration == 1.0 for r in runs)
    draws = {(r.perturb, r.seed) for r in runs}
    assert len(draws) == 3  # the same draws for every arm and grid point
    assert all(0.001 <= p < 0.01 and 0 <= s < 100 for p, s in draws)
    assert [r.run_id for r in StudySpec.from_dict(data).runs()] == [r.run_id for r in runs]
    other = StudySpec.from_dict({**data, "study": {"draws": 3, "seed": 5}}).runs()
    assert {(r.perturb, r.seed) for r in other} != draws
    assert spec.varied == ("arm", "estimator", "noise_std", "perturb", "seed")


def test_the_spec_written_as_toml_reads_back_the_same(tmp_path: Path) -> None:
    spec = load_spec(EXAMPLES / "smoke.toml")
    path = tmp_path / "spec.toml"
    path.write_text(spec.toml_text())
    again = load_spec(path)
    assert again == spec
    assert [r.run_id for r in again.runs()] == [r.run_id for r in spec.runs()]


def test_the_urdf_path_is_taken_relative_to_the_spec_file() -> None:
    spec = load_spec(EXAMPLES / "smoke.toml")
    paper = next(r for r in spec.runs() if r.arm == "paper")
    assert Path(paper.urdf) == robot_path("planar_2link").resolve()


def test_run_id_depends_on_every_input_but_the_timeout() -> None:
    run = RunSpec(robot="ur5", duration=5)
    assert run.run_id == RunSpec(robot="ur5", duration=5.0, timeout=1.0).run_id
    assert run.run_id != RunSpec(robot="ur5", duration=5.0, seed=1).run_id
    assert run.run_id != RunSpec(robot="ur5", duration=5.0, window=0.02).run_id


@pytest.mark.parametrize(
    ("tables", "key"),
    [
        ({"grid": {"noise": [0.0]}}, "grid.noise"),
        ({"grid": {"noise_std": [-1.0]}}, "grid.noise_std"),
        ({"grid": {"noise_std": 0.1}}, "grid.noise_std"),
        ({"grid": {"estimator": ["sum", "lms"]}}, "grid.estimator"),
        ({"defaults": {"rate": 0}}, "defaults.rate"),
        ({"random": {"learning_gain": {"log_uniform": [0, 10]}}}, "random.learning_gain"),
        ({"random": {"perturb": {"gauss": [0, 1]}}}, "random.perturb"),
        ({"random": {"perturb": [0.1, 0.2]}}, "random.perturb"),
        ({"grid": {"seed": [0]}, "random": {"seed": {"integers": [0, 9]}}}, "random.seed"),
        ({"study": {"draws": 0}}, "study.draws"),
        ({"study": {"workers": 2}}, "study.workers"),
        ({"sweep": {}}, "sweep"),
        ({"arms": []}, "arms"),
        ({"arms": [{"robot": "ur5", "urdf": "x.urdf"}]}, "arms[0].robot"),
        ({"arms": [{"robot": "ur5", "gripper": "x"}]}, "arms[0].gripper"),
        ({"arms": [{"robot": "ur6"}]}, "arms[0].robot"),
        ({"arms": [{"urdf": "/no/such/arm.urdf"}]}, "arms[0].urdf"),
    ],
)
def test_a_bad_spec_is_a_library_error_naming_the_key(tables: dict[str, object], key: str) -> None:
    with pytest.raises(InvalidArgument) as error:
        StudySpec.from_dict(base(**tables))
    assert error.value.argument == key
    assert str(error.value).startswith(f"{key}: ")


def test_a_file_that_is_not_toml_is_named(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("[study\nname = 1")
    with pytest.raises(InvalidArgument, match="not valid TOML"):
        load_spec(path)


def test_importing_the_studies_imports_neither_dask_nor_pyarrow() -> None:
    code = (
        "import sys, adaptkin.studies.runner, adaptkin.studies.summary, adaptkin.apps.cli\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed', "
        "'pyarrow')))"
    )
    src = str(Path(__file__).resolve().parents[2] / "src")
    output = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "PYTHONPATH": src},
    ).stdout
    assert output.strip() == "[]"


def test_without_pyarrow_the_table_asks_for_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    from adaptkin.studies.extras import require_distributed, require_pyarrow

    monkeypatch.setitem(sys.modules, "pyarrow", None)
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    with pytest.raises(MissingExtra, match=r"pip install 'adaptkin\[study\]'"):
        require_pyarrow()
    with pytest.raises(MissingExtra, match=r"pip install 'adaptkin\[study\]'"):
        require_distributed()
