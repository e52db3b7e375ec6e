"""The evaluation protocol: for each seed collect demonstrations, fit every learner, roll out.

One task (:class:`SeedTask`) is one (scenario, seed): it builds its own environment, so a
seed's :class:`~ringrail.eval.records.SeedResult` depends on nothing but the scenario and
the seed — the same numbers for any backend and any number of jobs.
:func:`run_evaluation` runs a list of seeds through :func:`ringrail.eval.runner.run_tasks`
into a result store under ``out`` and builds ``results.json``, ``results.csv``,
``report.md``, ``report.html``, the figures and the videos from the stored records
(:func:`write_evaluation`, also behind ``ringrail report``).

Videos are rendered from the stored per-step arrays of the first seed (its recorded joint
positions are replayed, :func:`write_seed_videos`) once the workers have exited, not in a
worker: rendering loads the GL stack (~70 MB) and ffmpeg runs beside it, which on top of
a full pool was what pushed the run's peak memory past its budget; and with Ray the
videos land in the driver's ``--out``, whichever node ran the seed.

Random streams: the seed is expanded with :class:`numpy.random.SeedSequence` into
independent integer seeds for the demonstrations, each learner and the environment's
resets (:func:`ringrail.eval.demosets.subseed`), so that e.g. adding a learner does not
change the demonstrations.
"""

from __future__ import annotations

import numbers
import os
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ringrail._validation import check_scalar
from ringrail.errors import InvalidParameterError
from ringrail.eval._procs import release_free_memory
from ringrail.eval.demosets import collect, subseed
from ringrail.eval.machine import machine_description
from ringrail.eval.metrics import METRIC_NAMES
from ringrail.eval.records import LearnerRecord, SeedResult

__all__ = [
    "DEFAULT_LEARNERS",
    "DEFAULT_SEEDS",
    "EvalConfig",
    "SeedTask",
    "check_inputs",
    "collect",
    "collect_results",
    "evaluate_seed",
    "machine_description",
    "run_evaluation",
    "subseed",
    "write_evaluation",
    "write_seed_videos",
]

DEFAULT_LEARNERS = ("gmm", "tlfsd", "proposed")
# Chosen so that the README's first command (`ringrail evaluate`) takes a few minutes on
# two cores; the documented tables use --seeds 20 or more.
DEFAULT_SEEDS = 20


@dataclass(frozen=True)
class EvalConfig:
    """What one evaluation scenario runs (everything but the seeds).

    Attributes:
        learners: registered learner names.
        operator: teleoperator preset of :class:`ringrail.demos.ScriptedTeleoperator`.
        n_demos: demonstrations collected per seed.
        demos: path of a demonstration file to use for every seed instead of collecting.
        rail: ``RailSpec.to_dict()`` of the rail, or None for the built-in default.
        env_kwargs: extra keyword arguments of ``gym.make``.
        learner_kwargs: learner name → hyper-parameters.
        n_failed: when set, the demo set is assembled to have exactly this many failed
            demonstrations (see :func:`ringrail.eval.sweep.mixed_demo_set`).
        end_tolerance: the ring's centre must come within this distance (m, along the
            wire) of the task segment's end to count as having reached it; 3 mm, less
            than the ring's inner radius.
        completion_threshold: progress fraction that counts as the end instead, or None
            to derive it from ``end_tolerance`` and the rail (0.991 on the default rail).
        settle_time: seconds the last target is held after the reproduction.
        scenario: a label for tables.
        video_width, video_height, video_camera, frame_stride, video_fps: video settings.
    """

    learners: tuple[str, ...] = DEFAULT_LEARNERS
    operator: str = "study"
    n_demos: int = 5
    demos: str | None = None
    rail: dict | None = None
    env_kwargs: dict = field(default_factory=dict)
    learner_kwargs: dict = field(default_factory=dict)
    n_failed: int | None = None
    end_tolerance: float = 0.003
    completion_threshold: float | None = None
    settle_time: float = 0.5
    scenario: str = "default"
    video_width: int = 480
    video_height: int = 360
    video_camera: str = "overhead"
    frame_stride: int = 2
    video_fps: float | None = None

    def __post_init__(self):
        if not self.learners or not all(isinstance(n, str) and n for n in self.learners):
            raise InvalidParameterError(
                f"learners must be a non-empty sequence of names, got {self.learners!r}"
            )
        if len(set(self.learners)) != len(self.learners):
            raise InvalidParameterError(f"learners must not repeat, got {self.learners!r}")
        object.__setattr__(self, "learners", tuple(self.learners))
        if not isinstance(self.n_demos, int) or self.n_demos < 1:
            raise InvalidParameterError(f"n_demos must be a positive integer, got {self.n_demos!r}")
        if self.n_failed is not None and (
            not isinstance(self.n_failed, int) or not 0 <= self.n_failed <= self.n_demos
        ):
            raise InvalidParameterError(
                f"n_failed must be an integer in [0, n_demos={self.n_demos}], got {self.n_failed!r}"
            )
        if self.completion_threshold is not None and not 0 < self.completion_threshold <= 1:
            raise InvalidParameterError(
                f"completion_threshold must be None or in (0, 1], got {self.completion_threshold!r}"
            )
        if not isinstance(self.end_tolerance, (int, float)) or not 0 <= self.end_tolerance < 0.1:
            raise InvalidParameterError(
                f"end_tolerance must be in [0, 0.1) m, got {self.end_tolerance!r}"
            )
        for name in ("video_width", "video_height", "frame_stride"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise InvalidParameterError(f"{name} must be a positive integer, got {v!r}")
        if self.demos is not None and self.n_failed is not None:
            raise InvalidParameterError(
                "demos and n_failed cannot be combined: a loaded file fixes the mix"
            )
        if self.demos is not None and self.rail is not None:
            # The file's own rail_spec is used (the demos were recorded on it); a second
            # rail would be silently ignored.
            raise InvalidParameterError(
                f"demos and rail cannot be combined: {self.demos!r} fixes the rail it was "
                "recorded on"
            )

    def to_dict(self) -> dict:
        """JSON-able form (for results.json)."""
        d = asdict(self)
        d["learners"] = list(self.learners)
        return d


# ---------------------------------------------------------------------------- one seed


def _rail_spec(config: EvalConfig, demo_meta: dict | None = None):
    from ringrail.geometry import RailSpec, as_rail_spec

    if demo_meta and demo_meta.get("rail_spec"):
        return RailSpec.from_dict(demo_meta["rail_spec"])
    return as_rail_spec(config.rail)


def _make_env(config: EvalConfig, spec, render: bool, demo_meta: dict | None = None):
    import gymnasium as gym

    import ringrail  # noqa: F401  (registers the env id)

    kwargs = dict((demo_meta or {}).get("env_kwargs") or {})
    kwargs.pop("rail", None)
    kwargs.pop("render_mode", None)
    # The teleoperators drive absolute pose targets (collect_demos requires it).
    kwargs.setdefault("action_mode", "pose")
    kwargs.update(config.env_kwargs)
    if render:
        kwargs.update(
            render_mode="rgb_array",
            width=config.video_width,
            height=config.video_height,
            camera=config.video_camera,
        )
    env_id = (demo_meta or {}).get("env_id") or "ringrail/RingRail-v0"
    # The registered 1000-step limit (20 s) is shorter than a careful operator's run of
    # the default rail; collect_demos gets an explicit per-operator budget instead.
    return gym.make(env_id, rail=spec, max_episode_steps=_STEP_CAP, **kwargs)


_STEP_CAP = 1_000_000


def _demo_arrays(d) -> dict:
    return {
        "t": np.asarray(d.t),
        "pose": np.asarray(d.pose),
        "contact": np.asarray(d.contact),
        "clearance": np.asarray(d.clearance),
    }


def _rollout_arrays(r) -> dict:
    return {
        "t": r.t,
        "pose": r.pose,
        "contact": r.contact,
        "clearance": r.clearance,
        "command": r.command,
        "qpos": r.qpos,  # replayed by the videos
    }


def _nan_metrics() -> dict:
    m = {k: float("nan") for k in METRIC_NAMES}
    m["success"] = 0.0  # a learner that crashes did not do the task
    return m


def scenario_demo_set(config: EvalConfig, env, seed: int):
    """The demonstrations of ``seed`` in ``config``'s scenario, made in ``env``.

    The operator preset with the sub-seeds ``"demos"`` (operator) and ``("demos", 1)``
    (resets); or, when ``config.n_failed`` is set, a mix of exactly that many failed
    demonstrations from the sub-seed ``"pool"`` (:func:`ringrail.eval.demosets.mixed_demo_set`).

    Returns:
        ``(demo_set, mix_info)``; ``mix_info`` is None unless the set is a mix.
    """
    from ringrail.demos import ScriptedTeleoperator

    if config.n_failed is None:
        operator = ScriptedTeleoperator.from_preset(
            config.operator, random_state=subseed(seed, "demos")
        )
        return collect(env, operator, config.n_demos, seed=subseed(seed, "demos", 1)), None
    from ringrail.eval.demosets import mixed_demo_set

    return mixed_demo_set(
        env, config.operator, config.n_demos, config.n_failed, seed=subseed(seed, "pool")
    )


def evaluate_seed(
    config: EvalConfig, seed: int, *, keep_arrays: bool = False, video_dir: str | None = None
) -> SeedResult:
    """Run the protocol for one seed: demonstrations, fits, rollouts, metrics.

    Args:
        config: the scenario.
        seed: the evaluation seed (>= 0).
        keep_arrays: also return the per-step arrays of demos and rollouts (for figures).
        video_dir: when given, also write one MP4 per learner and a side-by-side
            comparison into this directory (:func:`write_seed_videos`; implies
            ``keep_arrays``).

    Returns:
        The seed's record; a learner that raises is a result (its ``error``), not a crash.
    """
    from ringrail.demos import load_demos
    from ringrail.eval.rollout import rollout_learner
    from ringrail.learners import make_learner

    seed = check_scalar(seed, "seed", numbers.Integral, min_val=0)
    t_start = time.perf_counter()
    cpu_start = time.process_time()
    demo_meta = None
    if config.demos is not None:
        demo_set = load_demos(config.demos)
        demo_meta = dict(demo_set.meta)
    spec = _rail_spec(config, demo_meta)
    keep_arrays = keep_arrays or video_dir is not None
    env = _make_env(config, spec, render=False, demo_meta=demo_meta)
    release_free_memory()  # the scene compiler's scratch, before the fits allocate theirs
    try:
        t0 = time.perf_counter()
        mix_info = None
        if config.demos is None:
            demo_set, mix_info = scenario_demo_set(config, env, seed)
        demo_time = time.perf_counter() - t0
        demos = list(demo_set)
        threshold = completion_threshold(config, env.unwrapped.rail)
        success_pos = [np.asarray(d.pose)[:, :3] for d in demos if not d.failed]
        records, rollouts = [], {}
        for i, name in enumerate(config.learners):
            fit_time = rollout_time = float("nan")
            try:
                learner = make_learner(
                    name,
                    random_state=subseed(seed, "learner", i),
                    **dict(config.learner_kwargs.get(name, {})),
                )
                t0 = time.perf_counter()
                learner.fit_demos(demo_set)
                fit_time = time.perf_counter() - t0
                ro = rollout_learner(
                    env,
                    learner,
                    seed=subseed(seed, "env"),
                    name=name,
                    settle_time=config.settle_time,
                )
                rollout_time = ro.rollout_time
                rec = LearnerRecord(
                    name,
                    ro.metrics(success_pos, threshold),
                    fit_time=fit_time,
                    rollout_time=rollout_time,
                )
                rollouts[name] = ro
            except Exception as exc:
                rec = LearnerRecord(
                    name,
                    _nan_metrics(),
                    error=f"{type(exc).__name__}: {exc}",
                    traceback=traceback.format_exc(limit=6),
                    fit_time=fit_time,
                    rollout_time=rollout_time,
                )
            records.append(rec)
        arrays = None
        if keep_arrays:
            rail = env.unwrapped.rail
            s = np.linspace(0.0, rail.length, 600)
            arrays = {
                "rail_points": np.asarray(rail.point(s)),
                "corridor_halfwidth": _corridor_halfwidth(spec),
                "demos": [_demo_arrays(d) for d in demos],
                "rollouts": {k: _rollout_arrays(v) for k, v in rollouts.items()},
            }
        result = SeedResult(
            scenario=config.scenario,
            seed=seed,
            n_demos=len(demos),
            n_failed_demos=int(sum(bool(d.failed) for d in demos)),
            completion_threshold=threshold,
            records=tuple(records),
            mix=mix_info,
            demo_time=demo_time,
            total_time=time.perf_counter() - t_start,
            cpu_time=time.process_time() - cpu_start,
            arrays=arrays,
        )
    finally:
        env.close()
    if video_dir is not None:
        write_seed_videos(config, arrays, video_dir)
    return result


def write_seed_videos(config: EvalConfig, arrays: dict, video_dir: str | os.PathLike) -> list[str]:
    """Render the videos of a seed from its kept arrays: one per learner and a comparison.

    The recorded joint positions of each rollout (``arrays["rollouts"][name]["qpos"]``,
    shape (T, 6)) are replayed in a fresh rendering environment of the seed's rail, so
    the frames show exactly the rollouts that were scored
    (:func:`ringrail.eval.rollout.iter_lockstep_frames`).

    Args:
        config: the scenario (video size, camera, frame stride, the rail or demo file).
        arrays: :attr:`SeedResult.arrays` of the seed.
        video_dir: the directory to write into.

    Returns:
        The file names written, relative to ``video_dir`` (none if no learner rolled out
        or the arrays predate recorded joint positions).
    """
    from types import SimpleNamespace

    rollouts = {
        name: SimpleNamespace(**ro)
        for name, ro in (arrays or {}).get("rollouts", {}).items()
        if "qpos" in ro
    }
    if not rollouts:
        return []
    demo_meta = None
    if config.demos is not None:
        from ringrail.demos import load_demos

        demo_meta = dict(load_demos(config.demos).meta)
    from ringrail.eval.video import write_rollout_videos

    video_dir = Path(video_dir)
    env = _make_env(config, _rail_spec(config, demo_meta), render=True, demo_meta=demo_meta)
    try:
        env.reset(seed=0)  # valid state for every body the replay does not set
        return write_rollout_videos(env, rollouts, video_dir, config)
    finally:
        env.close()  # its GL contexts
        release_free_memory()


def completion_threshold(config: EvalConfig, rail) -> float:
    """The progress fraction that counts as the rail's end for ``config`` on ``rail``."""
    if config.completion_threshold is not None:
        return float(config.completion_threshold)
    span = float(rail.s_end - rail.s_start)
    return float(min(1.0, max(1e-6, 1.0 - config.end_tolerance / span)))


def _corridor_halfwidth(spec) -> float | None:
    """Offset of the ring centre from the wire's axis at which a perpendicular ring touches."""
    try:
        return float(spec.ring_inner_radius - spec.wire_radius)
    except AttributeError:
        return None


@dataclass(frozen=True)
class SeedTask:
    """One (scenario, seed) of ``evaluate``/``sweep``, for :func:`ringrail.eval.runner.run_tasks`.

    Attributes:
        config: the scenario.
        seed: the evaluation seed.
        keep_arrays: keep per-step arrays for figures and videos.
    """

    config: EvalConfig
    seed: int
    keep_arrays: bool = False

    @property
    def shared_rails(self) -> tuple:
        """The rail of the environment this task builds (for the runner's fork server)."""
        return () if self.config.demos is not None else (self.config.rail,)

    @property
    def key(self) -> str:
        from ringrail.eval.store import task_key

        spec = {
            "config": self.config.to_dict(),
            "seed": self.seed,
            "arrays": self.keep_arrays,
        }
        return task_key(f"seed{self.seed:05d}", spec)

    def run(self) -> SeedResult:
        return evaluate_seed(self.config, self.seed, keep_arrays=self.keep_arrays)


# ---------------------------------------------------------------------------- many seeds


def validate_seeds(seeds: Sequence[int]) -> list[int]:
    """``seeds`` as a list of distinct non-negative ints (``InvalidParameterError`` if not)."""
    seeds = list(seeds)
    if not seeds:
        raise InvalidParameterError("seeds must not be empty")
    seeds = [
        check_scalar(s, f"seeds[{i}]", numbers.Integral, min_val=0) for i, s in enumerate(seeds)
    ]
    if len(set(seeds)) != len(seeds):
        raise InvalidParameterError(f"seeds must not repeat, got {seeds!r}")
    return seeds


def check_inputs(config: EvalConfig) -> None:
    """Fail before any task runs on what would otherwise fail in every seed.

    Checks that every learner name is registered, that each learner accepts its
    ``learner_kwargs`` — the keywords (constructor) and their values (the learner's own
    parameter validation, which ``fit`` would run in every seed) —, that the operator
    preset and the rail exist, and that the ``demos`` file can be read and holds
    demonstrations the learners can use (at least two steps each).

    Raises:
        InvalidParameterError: naming the bad option and value.
        FileNotFoundError: ``config.demos`` is not a file.
    """
    from ringrail.demos import OPERATOR_PRESETS
    from ringrail.learners import make_learner

    unknown = sorted(set(config.learner_kwargs) - set(config.learners))
    if unknown:
        raise InvalidParameterError(
            f"learner_kwargs names learners that are not evaluated: {unknown!r}"
        )
    for name in config.learners:
        kwargs = config.learner_kwargs.get(name, {})
        if not isinstance(kwargs, dict):
            raise InvalidParameterError(f"learner_kwargs[{name!r}] must be a dict, got {kwargs!r}")
        try:
            learner = make_learner(name, random_state=0, **kwargs)
        except TypeError as exc:
            raise InvalidParameterError(
                f"learner_kwargs[{name!r}] = {kwargs!r} is not accepted by {name!r}: {exc}"
            ) from None
        except ValueError as exc:  # an unknown name; the message lists the available ones
            if isinstance(exc, InvalidParameterError):
                raise
            raise InvalidParameterError(str(exc)) from None
        validate = getattr(learner, "_validate_params", None)  # the check ``fit`` starts with
        if validate is not None:
            try:
                validate()
            except (ValueError, TypeError) as exc:
                raise InvalidParameterError(
                    f"learner_kwargs[{name!r}] = {kwargs!r}: {exc}"
                ) from None
    if config.demos is None and config.operator not in OPERATOR_PRESETS:
        raise InvalidParameterError(
            f"operator must be one of {sorted(OPERATOR_PRESETS)!r}, got {config.operator!r}"
        )
    if config.rail is not None:
        from ringrail.geometry import as_rail_spec

        as_rail_spec(config.rail)
    if config.demos is not None:
        _check_demos_file(config.demos)


def _check_demos_file(path) -> None:
    from ringrail.demos import load_demos
    from ringrail.learners.preprocess import validate_demos

    if not Path(path).is_file():
        raise FileNotFoundError(f"demos file {os.fspath(path)!r} does not exist")
    demos = list(load_demos(path))
    try:
        validate_demos(
            [np.asarray(d.pose) for d in demos],
            [np.asarray(d.contact) for d in demos],
            name_X="demonstrations",
            name_labels="contact labels",
        )
    except ValueError as exc:
        raise InvalidParameterError(
            f"demos file {os.fspath(path)!r} cannot be learned from: {exc}"
        ) from None


def collect_results(
    config: EvalConfig,
    seed_results: Sequence[SeedResult],
    *,
    jobs: int | None = None,
    wall_time: float = float("nan"),
    backend: str = "local",
    machine: str | None = None,
) -> dict:
    """Assemble the ``results.json`` dict from per-seed records."""
    import ringrail
    from ringrail.eval.aggregate import aggregate_records, paired_success, summarise
    from ringrail.eval.report import SCHEMA

    records, timing_rows, mixes = [], [], []
    for sr in seed_results:
        for rec in sr.records:
            row = {
                "scenario": sr.scenario,
                "seed": sr.seed,
                "learner": rec.learner,
                "n_demos": sr.n_demos,
                "n_failed_demos": sr.n_failed_demos,
                "metrics": dict(rec.metrics),
            }
            if rec.error:
                row["error"] = rec.error
            records.append(row)
            timing_rows.append(
                {
                    "seed": sr.seed,
                    "learner": rec.learner,
                    "fit_time": rec.fit_time,
                    "rollout_time": rec.rollout_time,
                }
            )
        if sr.mix:
            mixes.append({"seed": sr.seed, **sr.mix})
    summary = aggregate_records(records, METRIC_NAMES)
    for name in summary:
        errs = [r["error"] for r in records if r["learner"] == name and r.get("error")]
        summary[name]["errors"] = len(errs)
        if errs:
            summary[name]["first_error"] = errs[0]
    learners = list(summary)
    paired = {}
    if len(learners) > 1:
        ref = "proposed" if "proposed" in learners else learners[-1]
        for other in learners:
            if other != ref:
                paired[f"{ref} vs {other}"] = {
                    "a": ref,
                    "b": other,
                    **paired_success(records, ref, other),
                }
    fit_time = {
        name: summarise(t["fit_time"] for t in timing_rows if t["learner"] == name)
        for name in summary
    }
    roll_time = {
        name: summarise(t["rollout_time"] for t in timing_rows if t["learner"] == name)
        for name in summary
    }
    results = {
        "schema": SCHEMA,
        "ringrail_version": ringrail.__version__,
        "config": config.to_dict() | {"rail_name": _rail_name(config)},
        "seeds": [sr.seed for sr in seed_results],
        "completion_threshold": seed_results[0].completion_threshold if seed_results else None,
        "records": records,
        "summary": summary,
        "paired": paired,
        "timing": {
            "backend": backend,
            "jobs": jobs,
            "wall_time": wall_time,
            "seconds_per_seed": wall_time / max(1, len(seed_results)),
            "machine": machine or machine_description(),
            "fit_time": fit_time,
            "rollout_time": roll_time,
            "demo_time": summarise(sr.demo_time for sr in seed_results),
            "per_seed": timing_rows,
        },
    }
    if mixes:
        results["mix"] = mixes
    return results


def _rail_name(config: EvalConfig) -> str:
    if config.rail is not None:
        if isinstance(config.rail, dict):
            return str(config.rail.get("name", "custom"))
        return str(config.rail)
    if config.demos is not None:
        return f"from {Path(config.demos).name}"
    return "default"


def config_from_dict(d: dict) -> EvalConfig:
    """The :class:`EvalConfig` whose ``to_dict()`` is ``d`` (extra keys such as ``rail_name``
    are ignored)."""
    names = EvalConfig.__dataclass_fields__
    return EvalConfig(**{k: v for k, v in d.items() if k in names})


def run_evaluation(
    config: EvalConfig,
    seeds: Sequence[int],
    out_dir: str | os.PathLike,
    *,
    jobs: int | None = None,
    backend: str = "local",
    address: str | None = None,
    resume: bool = False,
    video: bool = True,
    figures: bool = True,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
) -> dict:
    """Evaluate ``config`` over ``seeds`` and write every artefact into ``out_dir``.

    The run's files appear in ``out_dir`` together, once everything is written
    (:class:`~ringrail.eval.store.RunDirectory`); until then finished tasks are kept in
    ``.<out_dir>.partial`` for ``resume``. Figures and videos show the first seed. Files:
    ``run.json``, ``tasks/``, ``results.json``, ``results.csv``, ``report.md``,
    ``report.html``, ``fig_paths.png`` (the study's Fig. 7), ``fig_quaternion.png``
    (Fig. 8), ``fig_rpy.png`` (Figs. 9–11), ``fig_clearance.png``,
    ``fig_success_rate.png`` and, with ``video``, ``videos/<learner>.mp4`` and
    ``videos/comparison.mp4``.

    Args:
        config: the scenario.
        seeds: distinct non-negative seeds.
        out_dir: the output directory.
        jobs: local worker processes (default: every usable core).
        backend: ``"local"`` or ``"ray"``.
        address: Ray cluster to join (``backend="ray"``; None starts a local instance).
        resume: reuse the finished tasks of an interrupted or earlier run in ``out_dir``.
        video, figures: write videos and figures of the first seed.
        progress: show a progress bar.
        log: called with one summary line at the end.

    Returns:
        The results dict written to ``results.json``.

    Raises:
        InvalidParameterError, FileNotFoundError: bad seeds or inputs
            (:func:`check_inputs`), before any task runs.
        OutputPathError: ``out_dir`` cannot be written, before any task runs.
    """
    from ringrail.eval.runner import resolve_jobs, run_and_commit
    from ringrail.eval.store import RunDirectory

    seeds = validate_seeds(seeds)
    check_inputs(config)
    jobs = resolve_jobs(jobs)
    run_dir = RunDirectory(out_dir, resume=resume)
    tasks = [
        SeedTask(config, s, keep_arrays=(figures or video) and i == 0) for i, s in enumerate(seeds)
    ]
    run = {
        "command": "evaluate",
        "config": config.to_dict(),
        "seeds": seeds,
        "tasks": [t.key for t in tasks],
        "figures": figures,
        "video": video,
    }
    results = run_and_commit(
        run_dir.open(run),
        run,
        tasks,
        write_evaluation,
        backend=backend,
        jobs=jobs,
        address=address,
        progress=progress,
        desc=f"evaluate {config.scenario}",
    )
    if log:
        log(f"wrote {Path(out_dir) / 'results.json'}, results.csv, report.md, report.html")
    return results


def write_evaluation(out: str | os.PathLike, run: dict, seed_results: Sequence[SeedResult]) -> dict:
    """Write ``results.json``, ``results.csv``, videos, figures, ``report.md`` and ``.html``.

    Everything comes from ``run`` (``run.json``) and the stored records, so ``ringrail
    report`` rebuilds the same files without running anything but the video rendering.

    Returns:
        The results dict.
    """
    from ringrail.eval import plots, report
    from ringrail.eval.store import write_run_json

    out = Path(out)
    config = config_from_dict(run["config"])
    timing = run.get("timing", {})
    results = collect_results(
        config,
        seed_results,
        jobs=timing.get("jobs"),
        wall_time=float(timing.get("wall_time", float("nan"))),
        backend=timing.get("backend", "local"),
        machine=timing.get("machine"),
    )
    write_run_json(out, run)
    report.write_json(out / "results.json", results)
    report.write_csv(out / "results.csv", results["records"], METRIC_NAMES)
    arrays = seed_results[0].arrays if seed_results else None
    videos = []
    if run.get("video", False) and arrays:
        # Before the figures: matplotlib's memory and the renderer's need not add up.
        videos = [f"videos/{v}" for v in write_seed_videos(config, arrays, out / "videos")]
    fig_names: list[str] = []
    if run.get("figures", True) and arrays:
        fig_names = plots.save_all(
            out,
            arrays["rail_points"],
            arrays["demos"],
            arrays["rollouts"],
            results["summary"],
            arrays["corridor_halfwidth"],
            prefix="fig_",
        )
    report.write_report(out / "report.md", results, figures=fig_names, videos=videos)
    from ringrail.eval.html import write_html_report

    write_html_report(out / "report.html", out / "report.md")
    return results
