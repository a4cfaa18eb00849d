"""What a batch runs: the scenario files named by files, folders and globs,
one :class:`RunSpec` per run (keys and seeds), the outcomes a run can have
(:class:`RunStatus`), the columns of its row, and the guards' time limits."""

from __future__ import annotations

import enum
import glob
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

from .._arrays import plain as _plain
from ..errors import InputError, ScenarioError
from ..problem.scenario import PlannerSettings, check_seed, check_time_limit, check_work_limit, load_scenario

__all__ = ["RunStatus", "RESULT_FIELDS", "SCENARIO_SUFFIXES", "RunSpec", "collect_scenarios", "plan_runs",
           "soft_guard", "hard_guard"]


class RunStatus(str, enum.Enum):
    """Outcome of one run: the plan's status, or why there is no plan."""

    OPTIMAL = "optimal"
    FEASIBLE = "feasible"
    NOT_FOUND = "not_found"
    INVALID = "invalid"  #: the scenario file failed validation (``error`` says why)
    ERROR = "error"  #: an exception while planning or writing
    TIMEOUT = "timeout"  #: past its guard; interrupted or killed
    CRASHED = "crashed"  #: the worker process died, twice

    @property
    def solved(self) -> bool:
        return self in (RunStatus.OPTIMAL, RunStatus.FEASIBLE)


#: Columns of ``results.csv``, in order; a record holds the same keys.
#: ``planning_time_s`` is the wall-clock time of the :func:`planner.solve`
#: call, ``wall_time_s`` that of the whole run in the worker (load, solve,
#: write the plan file). ``work_limit`` is the work limit the run had (the
#: batch's, else the scenario's; empty: none), ``work`` the units it spent
#: and ``stopped_by`` which limit ended it (``time``, ``work``, or empty);
#: they come last, so readers of the older columns by position still work.
RESULT_FIELDS = (
    "scenario", "family", "repeat", "seed", "status", "cost", "optimal_cost", "lower_bound",
    "optimality_gap", "eta", "n_robots", "n_obstacles", "planning_time_s", "wall_time_s",
    "collision_checks",
    "switches", "planner", "time_limit", "optimal_only", "attempts", "message", "error",
    "scenario_path", "plan_file", "work_limit", "work", "stopped_by",
)

SCENARIO_SUFFIXES = (".yaml", ".yml")


def soft_guard(time_limit: float) -> float:
    """Seconds after which a run is interrupted inside its worker."""
    return time_limit + max(2.0, 0.5 * time_limit)


def hard_guard(time_limit: float) -> float:
    """Seconds after which the driver kills the worker running a run."""
    return soft_guard(time_limit) + max(2.0, 0.1 * time_limit)


@dataclass(frozen=True)
class RunSpec:
    """One run: scenario file ``scenario`` (absolute), repeat index, seeds.

    ``seed`` is the base seed (``None``: the scenario's own); the run uses
    ``seed + repeat``. ``time_limit`` ``None`` means the scenario's own, and
    so do ``optimal_only`` ``None`` (no waypoint fallback when true) and
    ``work_limit`` ``None`` (units of work, :mod:`planner.budget`).
    """

    key: str
    scenario: str
    family: str
    repeat: int = 0
    seed: int | None = None
    time_limit: float | None = None
    optimal_only: bool | None = None
    work_limit: int | None = None

    @property
    def run_seed(self) -> int | None:
        return None if self.seed is None else self.seed + self.repeat

    def task(self, outdir: Path) -> dict:
        """The plain-data argument of :func:`run_one`."""
        return {"key": self.key, "scenario": self.scenario, "family": self.family,
                "repeat": self.repeat, "seed": self.seed, "time_limit": self.time_limit,
                "optimal_only": self.optimal_only, "work_limit": self.work_limit,
                "plan_path": str(outdir / f"{self.key}.json")}


def _has_magic(s: str) -> bool:
    return any(c in s for c in "*?[")


def _scenarios_in(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if p.suffix in SCENARIO_SUFFIXES and p.is_file())


def collect_scenarios(inputs: Iterable[str | os.PathLike]) -> list[Path]:
    """Scenario files named by ``inputs``: files, folders (searched
    recursively for ``*.yaml`` / ``*.yml``) and glob patterns.

    Returns absolute paths, each once, in the order first named.

    Raises
    ------
    InputError
        An input that does not exist, a glob or folder that matches nothing.
    """
    out: dict[Path, None] = {}
    for item in inputs:
        text = os.fspath(item)
        if _has_magic(text) and not Path(text).exists():
            matches = [Path(m) for m in sorted(glob.glob(text, recursive=True))]
            if not matches:
                raise InputError(f"{text}: the pattern matches no file")
        else:
            matches = [Path(text)]
        for path in matches:
            if path.is_dir():
                found = _scenarios_in(path)
                if not found and not _has_magic(text):
                    raise InputError(f"{path}: no scenario files (*.yaml, *.yml) in this folder")
                out.update(dict.fromkeys(p.resolve() for p in found))
            elif path.exists():
                out[path.resolve()] = None
            else:
                raise InputError(f"{path}: no such file or folder")
    return list(out)


def _base_keys(paths: Sequence[Path]) -> list[str]:
    """Stems, with parent folder names prefixed where stems collide."""
    keys = [p.stem for p in paths]
    groups: dict[str, list[int]] = {}
    for i, k in enumerate(keys):
        groups.setdefault(k, []).append(i)
    for members in groups.values():
        if len(members) == 1:
            continue
        depth = max(len(paths[i].parts) for i in members)
        for up in range(1, depth + 1):
            labels = ["__".join(paths[i].parts[-up - 1:-1] + (paths[i].stem,)) for i in members]
            if len(set(labels)) == len(labels):
                break
        else:  # same folder, same stem: x.yaml and x.yml
            labels = ["__".join(paths[i].parts[1:-1] + (paths[i].name.replace(".", "_"),))
                      for i in members]
        for i, label in zip(members, labels):
            keys[i] = label
    if len(set(keys)) != len(keys):
        dup = sorted(k for k in set(keys) if keys.count(k) > 1)[0]
        raise InputError(f"two scenario files map to the same run name {dup!r}; rename one")
    return keys


def plan_runs(paths: Sequence[Path], *, repeat: int = 1, seed: int | None = None,
              time_limit: float | None = None,
              optimal_only: bool | None = None,
              work_limit: int | None = None) -> list[RunSpec]:
    """The runs of a batch, in a deterministic order (see the module notes
    for keys and seeds).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> root = pathlib.Path(tempfile.mkdtemp())
    >>> for folder in ("dense", "sparse"):
    ...     (root / folder).mkdir()
    ...     _ = (root / folder / "s1.yaml").write_text("robots: []")
    >>> runs = plan_runs(collect_scenarios([root]), repeat=2, seed=10)
    >>> [(r.key, r.family, r.run_seed) for r in runs]  # doctest: +NORMALIZE_WHITESPACE
    [('dense__s1.0', 'dense', 10), ('dense__s1.1', 'dense', 11),
     ('sparse__s1.0', 'sparse', 10), ('sparse__s1.1', 'sparse', 11)]
    """
    if isinstance(repeat, bool) or not isinstance(repeat, int) or repeat < 1:
        raise InputError(f"repeat: expected an integer >= 1, got {_plain(repeat)!r}")
    if seed is not None:
        seed = check_seed(seed, "seed")
    if time_limit is not None:
        time_limit = check_time_limit(time_limit, "time_limit")
    if work_limit is not None:
        work_limit = check_work_limit(work_limit, "work_limit")
    paths = [Path(p) for p in paths]
    specs = []
    for path, key in zip(paths, _base_keys(paths)):
        for r in range(repeat):
            specs.append(RunSpec(key if repeat == 1 else f"{key}.{r}", str(path),
                                 path.parent.name, r, seed, time_limit, optimal_only, work_limit))
    return specs


def _run_limit(spec: RunSpec) -> float:
    """The time limit the driver's hard guard assumes for ``spec``."""
    if spec.time_limit is not None:
        return spec.time_limit
    try:
        return load_scenario(spec.scenario).planner.time_limit
    except ScenarioError:
        return PlannerSettings().time_limit
