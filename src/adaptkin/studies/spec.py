r"""A study: arms, fixed values, a grid and seeded random draws of the factors, as runs.

A study spec is a TOML file (or the same tables as a Python dict, :meth:`StudySpec.from_dict`)::

    [study]
    name = "smoke"
    draws = 2          # random draws of the [random] factors (default 1)
    seed = 0           # seed of those draws
    timeout = 120.0    # wall-time limit per run [s]

    [defaults]         # fixed factors of every run (RunSpec defaults otherwise)
    duration = 1.0
    rate = 250.0

    [[arms]]           # one or more arms: catalogue name or URDF (relative to the spec file)
    name = "ur5"
    robot = "ur5"
    axes = "x,y,z,rx,ry,rz"

    [grid]             # full factorial: every combination of these lists
    estimator = ["sum", "stack"]
    seed = [0, 1]

    [random]           # seeded draws, the same draws for every arm and grid point
    noise_std = { uniform = [0.0, 1e-4] }
    learning_gain = { log_uniform = [1e2, 1e4] }

The runs are every arm x every grid point x every draw (:meth:`StudySpec.runs`), each a
:class:`~adaptkin.studies.run_spec.RunSpec`; the factors and their meaning are listed there.
Distributions: ``uniform = [lo, hi]``, ``log_uniform = [lo, hi]`` (``lo > 0``),
``integers = [lo, hi]`` (``lo <= k < hi``), ``choice = [a, b, ...]``. Every error names the key:
``InvalidArgument("grid.noise_std", ...)``.
"""

from __future__ import annotations

import itertools
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from adaptkin.arms.catalogue import robot_names
from adaptkin.exceptions import AdaptkinError, InvalidArgument
from adaptkin.studies.run_spec import ARM_FIELDS, FACTORS, RunSpec

__all__ = ["DISTRIBUTIONS", "StudySpec", "load_spec"]

#: Distributions of the ``[random]`` table.
DISTRIBUTIONS = ("uniform", "log_uniform", "integers", "choice")
_TABLES = ("study", "defaults", "arms", "grid", "random")
_STUDY_KEYS = ("name", "draws", "seed", "timeout")
_ARM_KEYS = ("name", *(f for f in ARM_FIELDS if f != "arm"))


def _unknown(where: str, keys: Any, valid: Any) -> None:
    bad = [k for k in keys if k not in valid]
    if bad:
        raise InvalidArgument(
            f"{where}.{bad[0]}" if where else bad[0],
            f"unknown key; valid: {', '.join(valid)}",
        )


def _checked(where: str, key: str, value: Any) -> Any:
    """``value`` as factor ``key`` would take it, or an error naming ``where.key``."""
    if key == "seed" and isinstance(value, float) and value.is_integer():
        value = int(value)
    try:
        RunSpec(robot="-", **{key: value})
    except (AdaptkinError, TypeError) as error:
        raise InvalidArgument(f"{where}.{key}", str(error)) from None
    return value


def _draw(form: tuple[str, tuple[Any, ...]], rng: np.random.Generator) -> Any:
    kind, args = form
    if kind == "uniform":
        return float(rng.uniform(args[0], args[1]))
    if kind == "log_uniform":
        return float(np.exp(rng.uniform(np.log(args[0]), np.log(args[1]))))
    if kind == "integers":
        return int(rng.integers(args[0], args[1]))
    return args[int(rng.integers(len(args)))]


def _distribution(key: str, value: Any) -> tuple[str, tuple[Any, ...]]:
    where = f"random.{key}"
    if not isinstance(value, dict) or len(value) != 1:
        raise InvalidArgument(
            where, f"must be one of {{ {' | '.join(DISTRIBUTIONS)} = [...] }}, got {value!r}"
        )
    ((kind, args),) = value.items()
    if kind not in DISTRIBUTIONS:
        raise InvalidArgument(where, f"unknown distribution {kind!r}; valid: {DISTRIBUTIONS}")
    if not isinstance(args, list) or not args:
        raise InvalidArgument(where, f"{kind} needs a non-empty list, got {args!r}")
    if kind == "choice":
        return kind, tuple(_checked(where, key, v) for v in args)
    if len(args) != 2 or not all(isinstance(a, (int, float)) for a in args):
        raise InvalidArgument(where, f"{kind} needs [low, high] numbers, got {args!r}")
    low, high = args
    if not low < high or (kind == "log_uniform" and low <= 0):
        raise InvalidArgument(where, f"{kind} needs low < high (and low > 0 for log), got {args}")
    if kind == "integers" and not all(isinstance(a, int) for a in args):
        raise InvalidArgument(where, f"integers needs integer bounds, got {args!r}")
    _checked(where, key, low)
    _checked(where, key, high if kind != "integers" else high - 1)
    return kind, (low, high)


def _arm(index: int, entry: Any, base_dir: Path | None) -> tuple[tuple[str, str], ...]:
    where = f"arms[{index}]"
    if not isinstance(entry, dict):
        raise InvalidArgument(where, f"must be a table, got {entry!r}")
    _unknown(where, entry, _ARM_KEYS)
    arm: dict[str, str] = {}
    for key, value in entry.items():
        if isinstance(value, list):
            value = ",".join(str(v) for v in value)
        if not isinstance(value, str):
            raise InvalidArgument(f"{where}.{key}", f"must be a string, got {value!r}")
        arm["arm" if key == "name" else key] = value
    if bool(arm.get("robot")) == bool(arm.get("urdf")):
        raise InvalidArgument(f"{where}.robot", "give exactly one of robot = NAME or urdf = PATH")
    if arm.get("robot") and arm["robot"] not in robot_names():
        raise InvalidArgument(
            f"{where}.robot",
            f"{arm['robot']!r} is not in the catalogue; valid: {', '.join(robot_names())}",
        )
    if arm.get("urdf") and base_dir is not None:
        arm["urdf"] = os.path.abspath(base_dir / arm["urdf"])  # symbolic links kept
    if arm.get("urdf") and not Path(arm["urdf"]).is_file():
        raise InvalidArgument(f"{where}.urdf", f"no such file: {arm['urdf']}")
    if arm.get("package_dirs") and base_dir is not None:
        dirs = arm["package_dirs"].split(",")
        arm["package_dirs"] = ",".join(os.path.abspath(base_dir / d) for d in dirs)
    arm.setdefault("arm", arm.get("robot") or Path(arm["urdf"]).stem)
    return tuple(arm.items())


@dataclass(frozen=True)
class StudySpec:
    """A study: what :meth:`runs` expands to (see the module docstring for the TOML form).

    Attributes:
        name: The study's name.
        arms: Each arm's fields (``arm``, ``robot`` or ``urdf``, task, ``params``) as pairs.
        defaults: Fixed factors of every run, as pairs.
        grid: Factors and their values, combined as a full factorial.
        random: Factors and their distribution ``(kind, args)``.
        draws: Number of random draws (shared by every arm and grid point).
        seed: Seed of the draws.
        timeout: Wall-time limit per run [s].
    """

    name: str
    arms: tuple[tuple[tuple[str, str], ...], ...]
    defaults: tuple[tuple[str, Any], ...] = ()
    grid: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    random: tuple[tuple[str, tuple[str, tuple[Any, ...]]], ...] = ()
    draws: int = 1
    seed: int = 0
    timeout: float = 600.0

    @classmethod
    def from_dict(cls, data: dict[str, Any], base_dir: str | Path | None = None) -> StudySpec:
        """A spec from the TOML's tables; relative URDF paths are taken from ``base_dir``.

        Raises:
            InvalidArgument: A bad table, key or value; the error's argument is the key
                (``"grid.noise_std"``, ``"arms[0].robot"``).
        """
        base = None if base_dir is None else Path(base_dir)
        _unknown("", data, _TABLES)
        for table in ("study", "defaults", "grid", "random"):
            if not isinstance(data.get(table, {}), dict):
                raise InvalidArgument(table, f"must be a table, got {data[table]!r}")
        study = data.get("study", {})
        _unknown("study", study, _STUDY_KEYS)
        arms_data = data.get("arms")
        if not isinstance(arms_data, list) or not arms_data:
            raise InvalidArgument("arms", "give at least one [[arms]] entry (robot or urdf)")
        arms = tuple(_arm(i, entry, base) for i, entry in enumerate(arms_data))
        sections = {t: data.get(t, {}) for t in ("defaults", "grid", "random")}
        seen: dict[str, str] = {}
        for table, content in sections.items():
            _unknown(table, content, FACTORS)
            for key in content:
                if key in seen:
                    raise InvalidArgument(f"{table}.{key}", f"is also given in [{seen[key]}]")
                seen[key] = table
        defaults = tuple((k, _checked("defaults", k, v)) for k, v in sections["defaults"].items())
        grid = []
        for key, values in sections["grid"].items():
            if not isinstance(values, list) or not values:
                raise InvalidArgument(f"grid.{key}", f"must be a non-empty list, got {values!r}")
            grid.append((key, tuple(_checked("grid", key, v) for v in values)))
        random = tuple((k, _distribution(k, v)) for k, v in sections["random"].items())
        draws = study.get("draws", 1)
        if isinstance(draws, bool) or not isinstance(draws, int) or draws < 1:
            raise InvalidArgument("study.draws", f"must be an integer >= 1, got {draws!r}")
        seed = study.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise InvalidArgument("study.seed", f"must be an integer >= 0, got {seed!r}")
        timeout = _checked("study", "timeout", study.get("timeout", 600.0))
        name = study.get("name", "study")
        if not isinstance(name, str):
            raise InvalidArgument("study.name", f"must be a string, got {name!r}")
        return cls(name, arms, defaults, tuple(grid), random, draws, seed, float(timeout))

    @property
    def varied(self) -> tuple[str, ...]:
        """The factors the study varies (grid and random), and ``arm`` if several."""
        names = [k for k, v in self.grid if len(v) > 1] + [k for k, _ in self.random]
        return (("arm",) if len(self.arms) > 1 else ()) + tuple(names)

    def runs(self) -> list[RunSpec]:
        """Every run: arms x grid points x draws, in that order.

        Raises:
            InvalidArgument: A combination is not a valid run (the error names the field).
        """
        rng = np.random.default_rng(self.seed)
        draws = [{k: _draw(form, rng) for k, form in self.random} for _ in range(self.draws)]
        keys = [k for k, _ in self.grid]
        points = [
            dict(zip(keys, p, strict=True)) for p in itertools.product(*(v for _, v in self.grid))
        ]
        runs = []
        for arm in self.arms:
            for point in points:
                for draw in draws:
                    values = {**dict(self.defaults), **dict(arm), **point, **draw}
                    runs.append(RunSpec(**values, timeout=self.timeout))
        return runs

    def to_dict(self) -> dict[str, Any]:
        """The TOML's tables (:meth:`from_dict` of it gives this spec back)."""
        arms = []
        for arm in self.arms:
            entry = dict(arm)
            arms.append({"name": entry.pop("arm"), **entry})
        return {
            "study": {
                "name": self.name,
                "draws": self.draws,
                "seed": self.seed,
                "timeout": self.timeout,
            },
            "defaults": dict(self.defaults),
            "arms": arms,
            "grid": {k: list(v) for k, v in self.grid},
            "random": {k: {kind: list(args)} for k, (kind, args) in self.random},
        }

    def toml_text(self) -> str:
        """The spec as TOML text (absolute URDF paths)."""
        lines: list[str] = []
        data = self.to_dict()
        for table in ("study", "defaults", "grid", "random"):
            lines.append(f"[{table}]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in data[table].items()]
            lines.append("")
        for arm in data["arms"]:
            lines.append("[[arms]]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in arm.items()]
            lines.append("")
        return "\n".join(lines)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, float):
        return repr(value) if np.isfinite(value) else ("nan" if np.isnan(value) else "inf")
    if isinstance(value, int):
        return str(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + " }"
    raise InvalidArgument("spec", f"cannot write {value!r} as TOML")


def load_spec(path: str | Path) -> StudySpec:
    """Read a study spec from a TOML file (URDF paths relative to the file's folder).

    Raises:
        InvalidArgument: The file cannot be read or parsed (``spec``), or a bad key or value
            (named as in :meth:`StudySpec.from_dict`).
    """
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python 3.10
        import tomli as tomllib
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as error:
        raise InvalidArgument("spec", f"cannot read {path}: {error}") from None
    except tomllib.TOMLDecodeError as error:
        raise InvalidArgument("spec", f"{path} is not valid TOML: {error}") from None
    return StudySpec.from_dict(data, base_dir=path.parent)
