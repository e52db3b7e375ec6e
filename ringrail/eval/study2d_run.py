"""Running the 2-D study (see :mod:`ringrail.eval.study2d`): its cells, through the one runner.

A cell is one learner fitted on one scenario (pattern, number of failed demos, seed):
:class:`CellTask`, run by :func:`ringrail.eval.runner.run_tasks` on any backend, with a
:class:`~ringrail.eval.records.CellResult` per cell. :func:`run_study` builds the cells of
the main table, the failed-demo sensitivity and the ablation, runs them (into a result
store under ``out`` when given, so ``--resume`` and ``ringrail report`` work as for
``evaluate``) and assembles the tables' data (:func:`assemble`);
:mod:`ringrail.eval.study2d_report` writes the tables and figures.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from numbers import Integral
from typing import Any

import numpy as np

from ringrail._validation import check_scalar
from ringrail.errors import InvalidParameterError
from ringrail.eval.aggregate import describe
from ringrail.eval.records import CellResult
from ringrail.eval.study2d_scenario import (
    METRICS,
    PATTERNS,
    Scenario,
    ScenarioConfig,
    generate_scenario,
    reproduction_metrics,
    success_mean_metrics,
)

__all__ = [
    "ABLATIONS",
    "METHODS",
    "STUDY_RMSE",
    "STUDY_SEED",
    "CellTask",
    "StudyConfig",
    "assemble",
    "paired_comparison",
    "run_method",
    "run_study",
    "study_cells",
    "write_study",
]

METHODS = ("gmm", "tlfsd", "proposed")

#: RMSE the study reports (its section 4.1); one run, unknown generator.
STUDY_RMSE = {
    "sine": {"proposed": 0.021, "gmm": 0.202, "tlfsd": 0.081},
    "cosine": {"proposed": 0.123, "gmm": 0.173, "tlfsd": 0.244},
}

#: The seed shown in the figure and the "study-like" table. Fixed to 0 before any
#: result was seen (not picked for looking good); its scenario has the default three
#: failed demos of six, like the study's "subset".
STUDY_SEED = 0

#: Ablation of the proposed cost: name -> keyword arguments given to the learner on top
#: of the caller's. ``alpha2..alpha5`` weigh the failure part of J_imit, J_avoid,
#: J_smooth and J_grad (the study's eqs. 11-14); ``avoid`` picks the printed eq. 12
#: (``"paper"``) or the one-sided near-in-time hinge (``"hinge"``); ``align`` picks DTW
#: alignment or plain linear resampling of the demos.
ABLATIONS: dict[str, dict[str, Any]] = {
    "full (defaults)": {},
    "no failure term of J_imit (alpha2=0)": {"alpha2": 0.0},
    # The study's form of that term: the DMM mode (the previous default weight 0.1).
    'J_imit imitates the DMM mode (failed_target="mode", alpha2=0.1)': {
        "failed_target": "mode",
        "alpha2": 0.1,
    },
    "no registration of the failed demos (register_failed=False)": {"register_failed": False},
    "no J_avoid (alpha3=0)": {"alpha3": 0.0},
    "no J_smooth (alpha4=0)": {"alpha4": 0.0},
    "no J_grad (alpha5=0)": {"alpha5": 0.0},
    'avoid="hinge"': {"avoid": "hinge"},
    'avoid="paper"': {"avoid": "paper"},
    # Not cost terms: the alignment of the demos before learning. These demos have no
    # time warp, so DTW can only add distortion; both are shown whatever the default is.
    'align="dtw"': {"align": "dtw"},
    'align="linear"': {"align": "linear"},
}


LearnerFactory = Callable[..., Any]


def _default_factory(name: str, random_state: Any = None, **kwargs: Any) -> Any:
    from ringrail.learners import make_learner  # imported late: the learners are heavy

    return make_learner(name, random_state=random_state, **kwargs)


def run_method(
    method: str,
    scenario: Scenario,
    *,
    random_state: int | None = 0,
    learner_kwargs: Mapping[str, Any] | None = None,
    n_steps: int | None = None,
    learner_factory: LearnerFactory | None = None,
) -> dict[str, Any]:
    """Fit one learner on a scenario and score its reproduction.

    ``"gmm"`` is fitted with every label ``False`` (the study's baseline does not
    distinguish failures); other methods get the scenario's labels.

    Args:
        method: Learner name, e.g. ``"gmm"``, ``"tlfsd"``, ``"proposed"``.
        scenario: The data.
        random_state: Seed given to the learner.
        learner_kwargs: Constructor keyword arguments (default: the learner's defaults).
        n_steps: Reproduction length (default: the scenario's ``n_steps``).
        learner_factory: ``factory(name, random_state=..., **kwargs)`` returning an
            unfitted learner (default: :func:`ringrail.learners.make_learner`).

    Returns:
        ``{"rmse", "violation", "max_excursion", "seconds", "Y", "error"}``; ``Y`` has
        shape ``(n_steps, 1)``. If the learner raises ``ValueError`` (e.g. no
        successful demo left), the metrics are NaN, ``Y`` is ``None`` and ``error``
        holds the message, so one impossible cell does not abort a study.
    """
    factory = learner_factory or _default_factory
    n_out = scenario.config.n_steps if n_steps is None else int(n_steps)
    labels = scenario.labels
    if method == "gmm":
        labels = [np.zeros_like(lab) for lab in labels]
    start = time.perf_counter()
    try:
        learner = factory(method, random_state=random_state, **dict(learner_kwargs or {}))
        learner.fit([x.copy() for x in scenario.X], [lab.copy() for lab in labels])
        Y = np.asarray(learner.reproduce(n_out), dtype=float)
        if Y.shape != (n_out, 1):
            raise InvalidParameterError(
                f"{method!r}.reproduce({n_out}) returned shape {Y.shape!r}, expected {(n_out, 1)!r}"
            )
        result: dict[str, Any] = reproduction_metrics(Y, scenario.config)
        result["error"] = None
    except ValueError as exc:  # includes RingRailError subclasses meant for bad input
        Y = None
        result = {m: float("nan") for m in METRICS}
        result["error"] = f"{type(exc).__name__}: {exc}"
    result["seconds"] = time.perf_counter() - start
    result["Y"] = Y
    return result


@dataclass(frozen=True)
class CellTask:
    """One learner on one scenario, for :func:`ringrail.eval.runner.run_tasks`.

    The scenario is drawn inside the task from its configuration and seed (cheap, and the
    same numbers wherever it runs), so a task is a few small values to send to a worker.

    Attributes:
        method: learner name.
        scenario: the scenario's configuration.
        seed: the scenario's ``random_state``, also the learner's.
        kwargs: the learner's keyword arguments.
        keep_y: keep the reproduction (for the figure of the study-like seed).
        factory: a stand-in for :func:`ringrail.learners.make_learner` (must be importable
            by name for worker processes), or None.
    """

    method: str
    scenario: ScenarioConfig
    seed: int
    kwargs: dict = field(default_factory=dict)
    keep_y: bool = False
    factory: LearnerFactory | None = None

    @property
    def key(self) -> str:
        from ringrail.eval.store import task_key

        f = self.factory
        spec = {
            "method": self.method,
            "scenario": asdict(self.scenario),
            "seed": self.seed,
            "kwargs": self.kwargs,
            "keep_y": self.keep_y,
            "factory": None if f is None else f"{f.__module__}.{f.__qualname__}",
        }
        return task_key(
            f"{self.scenario.pattern}-f{self.scenario.n_failed}-s{self.seed}-{self.method}", spec
        )

    def run(self) -> CellResult:
        sc = generate_scenario(self.scenario, random_state=self.seed)
        res = run_method(
            self.method,
            sc,
            random_state=self.seed,
            learner_kwargs=self.kwargs,
            learner_factory=self.factory,
        )
        arrays = {"Y": res["Y"]} if self.keep_y and res["Y"] is not None else None
        return CellResult(
            {m: res[m] for m in METRICS}, error=res["error"], seconds=res["seconds"], arrays=arrays
        )


def _check_names(
    name: str, values: Sequence[str], allowed: Sequence[str] | None
) -> tuple[str, ...]:
    if isinstance(values, str):
        values = (values,)
    values = tuple(values)
    if not values:
        raise InvalidParameterError(f"{name} must not be empty, got {values!r}")
    if allowed is not None:
        for v in values:
            if v not in allowed:
                raise InvalidParameterError(
                    f"{name} entries must be in {tuple(allowed)}, got {v!r}"
                )
    return values


@dataclass
class StudyConfig:
    """What :func:`run_study` runs.

    Attributes:
        seeds: Number of seeds; seeds ``first_seed .. first_seed + seeds - 1``.
        first_seed: First seed.
        patterns: Subset of ``("sine", "cosine")``.
        methods: Learner names.
        n_steps: Demo and reproduction length.
        n_failed: Failed demos of the main table.
        study_seed: The seed drawn in the figure and the study-like table.
        learner_kwargs: Per method, constructor keyword arguments (default: none, i.e.
            the learners' own defaults).
        sensitivity: Run the 1..n_demos failed-demo sweep.
        sensitivity_seeds: Seeds of the sweep (default: ``seeds``).
        ablation: Run the ablation of the proposed cost.
        ablation_seeds: Seeds of the ablation (default: ``seeds``).
        ablations: Name -> extra keyword arguments of ``"proposed"``.
        scenario: Extra :class:`ScenarioConfig` fields (besides pattern, n_steps, n_failed).
    """

    seeds: int = 20
    first_seed: int = 0
    patterns: tuple[str, ...] = PATTERNS
    methods: tuple[str, ...] = METHODS
    n_steps: int = 200
    n_failed: int = 3
    study_seed: int = STUDY_SEED
    learner_kwargs: dict[str, dict[str, Any]] = field(default_factory=dict)
    sensitivity: bool = True
    sensitivity_seeds: int | None = None
    ablation: bool = True
    ablation_seeds: int | None = None
    ablations: dict[str, dict[str, Any]] = field(default_factory=lambda: dict(ABLATIONS))
    scenario: dict[str, Any] = field(default_factory=dict)

    def validate(self) -> None:
        """Raise ``InvalidParameterError`` (a ``ValueError``) naming the first bad field."""
        check_scalar(self.seeds, "seeds", Integral, min_val=1)
        check_scalar(self.first_seed, "first_seed", Integral, min_val=0)
        check_scalar(self.study_seed, "study_seed", Integral, min_val=0)
        self.patterns = _check_names("patterns", self.patterns, PATTERNS)
        self.methods = _check_names("methods", self.methods, None)
        check_scalar(self.n_steps, "n_steps", Integral, min_val=10)
        for name in ("sensitivity_seeds", "ablation_seeds"):
            if getattr(self, name) is not None:
                check_scalar(getattr(self, name), name, Integral, min_val=1)
        if not isinstance(self.learner_kwargs, Mapping):
            raise InvalidParameterError(
                f"learner_kwargs must map method -> kwargs, got {self.learner_kwargs!r}"
            )
        if not isinstance(self.scenario, Mapping):
            raise InvalidParameterError(
                f"scenario must map ScenarioConfig fields to values, got {self.scenario!r}"
            )
        known = set(ScenarioConfig.__dataclass_fields__) - {"pattern", "n_steps", "n_failed"}
        for key in self.scenario:
            if key not in known:
                raise InvalidParameterError(
                    f"scenario fields must be in {sorted(known)}, got {key!r}"
                )
        # Building a config checks the scenario values and n_failed early.
        for p in self.patterns:
            self.scenario_config(p, self.n_failed)

    def scenario_config(self, pattern: str, n_failed: int) -> ScenarioConfig:
        """The :class:`ScenarioConfig` of one cell."""
        return ScenarioConfig(
            pattern=pattern, n_steps=self.n_steps, n_failed=n_failed, **self.scenario
        )

    def seed_list(self, count: int | None = None) -> list[int]:
        """Seeds of the main table (or of a sweep of ``count`` seeds)."""
        return list(
            range(self.first_seed, self.first_seed + (self.seeds if count is None else count))
        )


def _record(
    pattern: str, seed: int, method: str, res: Mapping[str, Any], **extra: Any
) -> dict[str, Any]:
    row = {"pattern": pattern, "seed": seed, "method": method}
    row.update(extra)
    row.update({m: res[m] for m in METRICS})
    row["seconds"] = res["seconds"]
    row["error"] = res["error"]
    return row


def _aggregate(rows: list[dict[str, Any]], keys: Sequence[str]) -> list[dict[str, Any]]:
    """Group rows by ``keys`` (order of first appearance) and summarise each metric."""
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault(tuple(row[k] for k in keys), []).append(row)
    out = []
    for key, members in groups.items():
        entry = dict(zip(keys, key))
        for m in METRICS:
            entry[m] = describe(r[m] for r in members)
        # How often the whole reproduction stayed inside the band (the study's claim).
        inside = [r["violation"] == 0.0 for r in members if np.isfinite(r["violation"])]
        entry["inside_band_fraction"] = float(np.mean(inside)) if inside else float("nan")
        entry["seconds"] = describe(r["seconds"] for r in members)
        errors = sorted({r["error"] for r in members if r["error"]})
        entry["errors"] = errors
        out.append(entry)
    return out


def paired_comparison(
    rows: Sequence[Mapping[str, Any]], reference: str = "proposed"
) -> list[dict[str, Any]]:
    """Seed-by-seed RMSE of ``reference`` against each other method (same data per seed).

    Returns:
        Per pattern and other method: ``wins`` (seeds where ``reference`` has the lower
        RMSE), ``n`` (seeds where both ran), and the median and geometric mean of
        ``rmse_other / rmse_reference`` (the study's "improves accuracy by x times").
    """
    by = {(r["pattern"], r["seed"], r["method"]): r["rmse"] for r in rows}
    patterns = list(dict.fromkeys(r["pattern"] for r in rows))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    out = []
    if reference not in methods:
        return out
    for p in patterns:
        for m in methods:
            if m == reference:
                continue
            pairs = [
                (by[(p, s, reference)], by[(p, s, m)])
                for (pp, s, mm) in by
                if pp == p and mm == reference and (p, s, m) in by
            ]
            pairs = [(a, b) for a, b in pairs if math.isfinite(a) and math.isfinite(b) and a > 0]
            ratio = np.array([b / a for a, b in pairs])
            out.append(
                {
                    "pattern": p,
                    "reference": reference,
                    "other": m,
                    "wins": int(sum(a < b for a, b in pairs)),
                    "n": len(pairs),
                    "median_ratio": float(np.median(ratio)) if pairs else float("nan"),
                    "geomean_ratio": float(np.exp(np.mean(np.log(ratio))))
                    if pairs
                    else float("nan"),
                }
            )
    return out


def _check_learners(config: StudyConfig, kwargs_of: Mapping[str, dict[str, Any]]) -> None:
    """Build every learner the study will fit once, so that an unknown method or a keyword
    its constructor does not take fails here instead of being recorded as "raised" in
    every cell (``run_method`` turns a fit's ``ValueError`` into a result)."""
    from ringrail.learners import make_learner

    unknown = sorted(
        set(config.learner_kwargs)
        - set(config.methods)
        - ({"proposed"} if config.ablation else set())
    )
    if unknown:
        raise InvalidParameterError(f"learner_kwargs names methods that are not run: {unknown!r}")
    checks = [(m, kwargs_of[m], f"learner_kwargs[{m!r}]") for m in config.methods]
    if config.ablation:
        base = dict(config.learner_kwargs.get("proposed", {}))
        checks += [
            ("proposed", {**base, **extra}, f"ablations[{name!r}]")
            for name, extra in config.ablations.items()
        ]
    for method, kwargs, where in checks:
        try:
            make_learner(method, random_state=0, **kwargs)  # ValueError names an unknown method
        except TypeError as exc:
            raise InvalidParameterError(
                f"{where} = {kwargs!r} is not accepted by {method!r}: {exc}"
            ) from None


def _config_dict(config: StudyConfig, seeds: list[int]) -> dict[str, Any]:
    d = asdict(config)
    d["seed_list"] = seeds
    d["scenario_defaults"] = {
        p: asdict(config.scenario_config(p, config.n_failed)) for p in config.patterns
    }
    return d


def study_cells(
    config: StudyConfig, learner_factory: LearnerFactory | None = None
) -> dict[str, list]:
    """The study's cells: ``{"main", "sensitivity", "ablation"}`` → list of (task, meta).

    ``meta`` holds what the tables need besides the record (pattern, seed, method and the
    number of failed demos or the ablation variant). The order is fixed by the
    configuration, so the records of a stored run can be matched to their cells again.
    """
    kwargs_of = {m: dict(config.learner_kwargs.get(m, {})) for m in config.methods}
    seeds = config.seed_list()
    seeds_main = seeds if config.study_seed in seeds else [config.study_seed] + seeds
    cells: dict[str, list] = {"main": [], "sensitivity": [], "ablation": []}
    for p in config.patterns:
        sc = config.scenario_config(p, config.n_failed)
        for s in seeds_main:
            for m in config.methods:
                task = CellTask(
                    m, sc, s, kwargs_of[m], keep_y=s == config.study_seed, factory=learner_factory
                )
                cells["main"].append(
                    (task, {"pattern": p, "seed": s, "method": m, "in_table": s in seeds})
                )
    if config.sensitivity:
        n_demos = config.scenario_config(config.patterns[0], 0).n_demos
        for p in config.patterns:
            for k in range(1, n_demos + 1):
                sc = config.scenario_config(p, k)
                for s in config.seed_list(config.sensitivity_seeds):
                    for m in config.methods:
                        task = CellTask(m, sc, s, kwargs_of[m], factory=learner_factory)
                        cells["sensitivity"].append(
                            (task, {"pattern": p, "seed": s, "method": m, "n_failed": k})
                        )
    if config.ablation:
        base = dict(config.learner_kwargs.get("proposed", {}))
        for p in config.patterns:
            sc = config.scenario_config(p, config.n_failed)
            for s in config.seed_list(config.ablation_seeds):
                for name, extra in config.ablations.items():
                    task = CellTask("proposed", sc, s, {**base, **extra}, factory=learner_factory)
                    cells["ablation"].append(
                        (task, {"pattern": p, "seed": s, "method": "proposed", "variant": name})
                    )
    return cells


def _res(rec: CellResult) -> dict[str, Any]:
    return {**rec.metrics, "error": rec.error, "seconds": rec.seconds}


def assemble(
    config: StudyConfig, cells: dict[str, list], records: dict[str, list], machine: dict
) -> dict:
    """The study's results from its cells and their records (in :func:`study_cells` order).

    Returns:
        ``{"results", "reproductions", "sensitivity", "ablation"}`` as :func:`run_study`
        writes them.
    """
    seeds = config.seed_list()
    rows, study_like, reproductions = [], {}, {}
    for (task, meta), rec in zip(cells["main"], records["main"], strict=True):
        p, s, m = meta["pattern"], meta["seed"], meta["method"]
        if meta["in_table"]:
            rows.append(_record(p, s, m, _res(rec)))
        if s == config.study_seed:
            failed = generate_scenario(task.scenario, random_state=s).failed_demos
            entry = study_like.setdefault(p, {"failed_demos": list(failed), "methods": {}})
            entry["methods"][m] = {**rec.metrics, "seconds": rec.seconds, "error": rec.error}
            reproductions.setdefault(p, {})[m] = (rec.arrays or {}).get("Y")
    results = {
        "description": "2-D study (sine/cosine) of ringrail.eval.study2d; metrics against the "
        "ground truth",
        "config": _config_dict(config, seeds),
        "machine": machine,
        "study_reference_rmse": STUDY_RMSE,
        "study_like": {"seed": config.study_seed, "patterns": study_like},
        "aggregate": _aggregate(rows, ("pattern", "method")),
        "paired": paired_comparison(rows),
        "reference_success_mean": _aggregate(
            [
                _record(
                    p,
                    s,
                    "success_mean",
                    success_mean_metrics(
                        generate_scenario(
                            config.scenario_config(p, config.n_failed), random_state=s
                        )
                    ),
                )
                for p in config.patterns
                for s in seeds
            ],
            ("pattern", "method"),
        ),
        "per_seed": rows,
    }
    sensitivity = None
    if config.sensitivity:
        srows = [
            _record(
                meta["pattern"], meta["seed"], meta["method"], _res(rec), n_failed=meta["n_failed"]
            )
            for (_, meta), rec in zip(cells["sensitivity"], records["sensitivity"], strict=True)
        ]
        sensitivity = {
            "description": "sensitivity to the number of failed demos (of n_demos)",
            "config": _config_dict(config, config.seed_list(config.sensitivity_seeds)),
            "machine": machine,
            "aggregate": _aggregate(srows, ("pattern", "n_failed", "method")),
            "per_seed": srows,
        }
    ablation = None
    if config.ablation:
        arows = [
            _record(meta["pattern"], meta["seed"], "proposed", _res(rec), variant=meta["variant"])
            for (_, meta), rec in zip(cells["ablation"], records["ablation"], strict=True)
        ]
        ablation = {
            "description": "ablation of the proposed cost (eqs. 10-14); kwargs added to the "
            "learner's defaults",
            "variants": {k: dict(v) for k, v in config.ablations.items()},
            "config": _config_dict(config, config.seed_list(config.ablation_seeds)),
            "machine": machine,
            "aggregate": _aggregate(arows, ("pattern", "variant")),
            "per_seed": arows,
        }
    return {
        "results": results,
        "reproductions": reproductions,
        "sensitivity": sensitivity,
        "ablation": ablation,
    }


def run_study(
    config: StudyConfig | None = None,
    out: str | os.PathLike | None = None,
    *,
    jobs: int | None = None,
    backend: str = "local",
    address: str | None = None,
    resume: bool = False,
    learner_factory: LearnerFactory | None = None,
    progress: bool = False,
    **overrides: Any,
) -> dict[str, Any]:
    """Run the 2-D study and (if ``out`` is given) write its figures and tables.

    Args:
        config: What to run (default :class:`StudyConfig`); ``overrides`` replace fields.
        out: Output directory (committed together at the end, with a result store for
            ``resume`` and ``ringrail report``); ``None`` writes nothing.
        jobs: Local worker processes (default: every usable core; 1 = in this process).
        backend, address, resume: as for :func:`ringrail.eval.evaluate.run_evaluation`.
        learner_factory: See :func:`run_method`; for stand-ins and plugins. With worker
            processes it must be importable by name.
        progress: Show a progress bar over the cells.
        **overrides: :class:`StudyConfig` fields, e.g. ``seeds=5``.

    Returns:
        ``{"results": ..., "sensitivity": ... or None, "ablation": ... or None,
        "files": [paths written]}``, the same content as the JSON files; the study-like
        reproductions are under ``results["study_like"]["reproductions"]``.

    Raises:
        InvalidParameterError: On a bad argument (e.g. ``seeds < 1``, an unknown pattern),
            before any learner runs.
    """
    from ringrail.eval.machine import machine_info
    from ringrail.eval.runner import resolve_jobs, run_tasks

    config = replace(config, **overrides) if config is not None else StudyConfig(**overrides)
    config.validate()
    jobs = resolve_jobs(jobs)
    kwargs_of = {m: dict(config.learner_kwargs.get(m, {})) for m in config.methods}
    if learner_factory is None:
        _check_learners(config, kwargs_of)
    # Taken before any fit: the code that ran is the code at the start.
    machine = machine_info()
    cells = study_cells(config, learner_factory)
    flat = [task for part in cells.values() for task, _ in part]
    # An ablation variant can repeat the defaults exactly (e.g. align="dtw" when DTW is the
    # default): the same computation, run once.
    unique = list({t.key: t for t in flat}.values())
    run_dir = None
    if out is not None:
        from ringrail.eval.store import RunDirectory

        run_dir = RunDirectory(out, resume=resume)
        run = {
            "command": "study2d",
            "config": asdict(config),
            "machine": machine,
            "factory": None
            if learner_factory is None
            else f"{learner_factory.__module__}.{learner_factory.__qualname__}",
            "tasks": [t.key for t in unique],
        }
        run_dir.open(run)
    try:
        t0 = time.perf_counter()
        by_key = dict(
            zip(
                (t.key for t in unique),
                run_tasks(
                    unique,
                    backend=backend,
                    jobs=jobs,
                    address=address,
                    store=None if run_dir is None else run_dir.store,
                    progress=progress,
                    desc="study2d",
                ),
            )
        )
        records = {part: [by_key[t.key] for t, _ in items] for part, items in cells.items()}
        data = assemble(config, cells, records, machine)
        files: list[str] = []
        if run_dir is not None:
            run["timing"] = {
                "wall_time": time.perf_counter() - t0,
                "jobs": jobs,
                "backend": backend,
            }
            files = _write(run_dir.path, run, config, data)
            run_dir.commit(run["tasks"])
            files = [os.fspath(run_dir.final / os.path.basename(f)) for f in files]
    finally:
        if run_dir is not None:
            run_dir.close()
    results_out = dict(data["results"])
    results_out["study_like"] = dict(
        data["results"]["study_like"], reproductions=data["reproductions"]
    )
    return {
        "results": results_out,
        "sensitivity": data["sensitivity"],
        "ablation": data["ablation"],
        "files": files,
    }


def _write(root, run: dict, config: StudyConfig, data: dict) -> list[str]:
    from ringrail.eval.html import write_html_report
    from ringrail.eval.store import write_run_json
    from ringrail.eval.study2d_report import write_outputs

    write_run_json(root, run)
    files = write_outputs(
        root, config, data["results"], data["reproductions"], data["sensitivity"], data["ablation"]
    )
    files.append(
        os.fspath(
            write_html_report(os.path.join(root, "report.html"), os.path.join(root, "table.md"))
        )
    )
    return files


def write_study(root, run: dict, records: Sequence[CellResult]) -> list[str]:
    """Rewrite a stored study's tables and figures from ``run`` (``run.json``) and the records
    of its tasks (in ``run["tasks"]`` order)."""
    config = StudyConfig(**_config_fields(run["config"]))
    config.validate()
    factory = None
    if run.get("factory"):
        import importlib

        module, _, name = run["factory"].rpartition(".")
        try:
            factory = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError):
            raise InvalidParameterError(
                f"run.json names the learner factory {run['factory']!r}, which "
                "cannot be imported here"
            ) from None
    cells = study_cells(config, factory)
    by_key = dict(zip(run["tasks"], records, strict=True))
    by_part = {part: [by_key[t.key] for t, _ in items] for part, items in cells.items()}
    return _write(root, run, config, assemble(config, cells, by_part, run.get("machine", {})))


def _config_fields(d: Mapping[str, Any]) -> dict[str, Any]:
    names = StudyConfig.__dataclass_fields__
    out = {k: v for k, v in d.items() if k in names}
    for k in ("patterns", "methods"):
        if k in out:
            out[k] = tuple(out[k])
    # JSON turned the (low, high) fields of ScenarioConfig into lists.
    out["scenario"] = {
        k: tuple(v) if isinstance(v, list) else v for k, v in out.get("scenario", {}).items()
    }
    return out


def _config_dict(config: StudyConfig, seeds: list[int]) -> dict[str, Any]:
    d = asdict(config)
    d["seed_list"] = seeds
    d["scenario_defaults"] = {
        p: asdict(config.scenario_config(p, config.n_failed)) for p in config.patterns
    }
    return d
