"""The evaluation protocol: for each seed collect demonstrations, fit every learner, roll out.

:func:`evaluate_seed` does one seed in one process and builds its own environment, so
that seeds can run in parallel processes (:func:`run_tasks`, ``--jobs``) and a seed's
result depends on nothing but the configuration and the seed: the same seed gives the
same numbers for any number of jobs. :func:`run_evaluation` runs a list of seeds and
writes ``results.json``, ``results.csv``, ``report.md``, the figures and the videos.

Random streams: the seed is expanded with :class:`numpy.random.SeedSequence` into
independent integer seeds for the demonstrations, each learner and the environment's
resets, so that e.g. adding a learner does not change the demonstrations.
"""

from __future__ import annotations

import os
import platform
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ringrail.eval.metrics import METRIC_NAMES

__all__ = [
    "DEFAULT_LEARNERS",
    "DEFAULT_SEEDS",
    "EvalConfig",
    "check_inputs",
    "evaluate_seed",
    "machine_description",
    "run_evaluation",
    "run_tasks",
    "subseed",
]

DEFAULT_LEARNERS = ("gmm", "tlfsd", "proposed")
# Chosen so that the README's first command (`ringrail evaluate`) takes a few minutes on
# two cores; the documented tables use --seeds 20 or more.
DEFAULT_SEEDS = 20

_TAGS = {"demos": 1, "env": 2, "learner": 3, "pool": 4}


def subseed(seed: int, tag: str, index: int = 0) -> int:
    """A 32-bit seed for one component (``tag``) of one evaluation seed.

    Args:
        seed: the evaluation seed, >= 0.
        tag: ``"demos"``, ``"env"``, ``"learner"`` or ``"pool"``.
        index: e.g. the learner's position, to separate streams of one kind.
    """
    if tag not in _TAGS:
        raise ValueError(f"tag must be one of {sorted(_TAGS)!r}, got {tag!r}")
    return int(np.random.SeedSequence([int(seed), _TAGS[tag], int(index)]).generate_state(1)[0])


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
            raise ValueError(f"learners must be a non-empty sequence of names, got {self.learners!r}")
        if len(set(self.learners)) != len(self.learners):
            raise ValueError(f"learners must not repeat, got {self.learners!r}")
        object.__setattr__(self, "learners", tuple(self.learners))
        if not isinstance(self.n_demos, int) or self.n_demos < 1:
            raise ValueError(f"n_demos must be a positive integer, got {self.n_demos!r}")
        if self.n_failed is not None and (not isinstance(self.n_failed, int) or not 0 <= self.n_failed <= self.n_demos):
            raise ValueError(f"n_failed must be an integer in [0, n_demos={self.n_demos}], got {self.n_failed!r}")
        if self.completion_threshold is not None and not 0 < self.completion_threshold <= 1:
            raise ValueError(f"completion_threshold must be None or in (0, 1], got {self.completion_threshold!r}")
        if not isinstance(self.end_tolerance, (int, float)) or not 0 <= self.end_tolerance < 0.1:
            raise ValueError(f"end_tolerance must be in [0, 0.1) m, got {self.end_tolerance!r}")
        for name in ("video_width", "video_height", "frame_stride"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if self.demos is not None and self.n_failed is not None:
            raise ValueError("demos and n_failed cannot be combined: a loaded file fixes the mix")
        if self.demos is not None and self.rail is not None:
            # The file's own rail_spec is used (the demos were recorded on it); a second
            # rail would be silently ignored.
            raise ValueError(f"demos and rail cannot be combined: {self.demos!r} fixes the rail it was recorded on")

    def to_dict(self) -> dict:
        """JSON-able form (for results.json)."""
        d = asdict(self)
        d["learners"] = list(self.learners)
        return d


def machine_description() -> str:
    """One line naming the machine, for reports."""
    try:
        import mujoco

        mj = mujoco.__version__
    except Exception:  # pragma: no cover - mujoco is a dependency
        mj = "?"
    return (f"{os.cpu_count()}-core {platform.machine()}, {platform.system()}, "
            f"Python {platform.python_version()}, mujoco {mj}")


# ---------------------------------------------------------------------------- one seed

def _rail_spec(config: EvalConfig, demo_meta: dict | None = None):
    from ringrail.geometry import RailSpec

    if demo_meta and demo_meta.get("rail_spec"):
        return RailSpec.from_dict(demo_meta["rail_spec"])
    if config.rail is not None:
        return RailSpec.from_dict(config.rail)
    return RailSpec.default()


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
        kwargs.update(render_mode="rgb_array", width=config.video_width, height=config.video_height,
                      camera=config.video_camera)
    env_id = (demo_meta or {}).get("env_id") or "ringrail/RingRail-v0"
    # The registered 1000-step limit (20 s) is shorter than a careful operator's run of
    # the default rail; collect_demos gets an explicit per-operator budget instead.
    return gym.make(env_id, rail=spec, max_episode_steps=_STEP_CAP, **kwargs)


_STEP_CAP = 1_000_000


def collect(env, operator, n: int, seed: int):
    """``collect_demos`` with the operator's own time limit (``suggested_steps``)."""
    from ringrail.demos import collect_demos

    u = env.unwrapped
    budget = operator.suggested_steps(u.rail, u.dt) if hasattr(operator, "suggested_steps") else None
    return collect_demos(env, operator, n, seed=seed, max_steps=budget)


def _demo_arrays(d) -> dict:
    return {"t": np.asarray(d.t), "pose": np.asarray(d.pose), "contact": np.asarray(d.contact),
            "clearance": np.asarray(d.clearance)}


def _rollout_arrays(r) -> dict:
    return {"t": r.t, "pose": r.pose, "contact": r.contact, "clearance": r.clearance, "command": r.command}


def _nan_metrics() -> dict:
    m = {k: float("nan") for k in METRIC_NAMES}
    m["success"] = 0.0  # a learner that crashes did not do the task
    return m


def evaluate_seed(config: EvalConfig, seed: int, *, keep_arrays: bool = False,
                  video_dir: str | None = None) -> dict[str, Any]:
    """Run the protocol for one seed: demonstrations, fits, rollouts, metrics.

    Args:
        config: the scenario.
        seed: the evaluation seed (>= 0).
        keep_arrays: also return the per-step arrays of demos and rollouts (for figures).
        video_dir: when given, render one MP4 per learner and a side-by-side comparison
            into this directory.

    Returns:
        dict with ``seed``, ``n_demos``, ``n_failed_demos``, ``records`` (one per learner:
        ``learner``, ``metrics``, ``error``), ``timing`` and, if asked, ``arrays`` and
        ``videos``.
    """
    from ringrail.demos import ScriptedTeleoperator, load_demos
    from ringrail.eval.rollout import render_rollout, rollout_learner
    from ringrail.learners import make_learner

    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    seed = int(seed)
    t_start = time.perf_counter()
    cpu_start = time.process_time()
    demo_meta = None
    if config.demos is not None:
        demo_set = load_demos(config.demos)
        demo_meta = dict(demo_set.meta)
    spec = _rail_spec(config, demo_meta)
    env = _make_env(config, spec, render=video_dir is not None, demo_meta=demo_meta)
    try:
        t0 = time.perf_counter()
        if config.demos is None:
            if config.n_failed is None:
                operator = ScriptedTeleoperator.from_preset(config.operator, random_state=subseed(seed, "demos"))
                demo_set = collect(env, operator, config.n_demos, seed=subseed(seed, "demos", 1))
                mix_info = None
            else:
                from ringrail.eval.sweep import mixed_demo_set

                demo_set, mix_info = mixed_demo_set(env, config.operator, config.n_demos, config.n_failed,
                                                    seed=subseed(seed, "pool"))
        else:
            mix_info = None
        demo_time = time.perf_counter() - t0
        demos = list(demo_set)
        threshold = completion_threshold(config, env.unwrapped.rail)
        success_pos = [np.asarray(d.pose)[:, :3] for d in demos if not d.failed]
        records, timing, rollouts = [], [], {}
        for i, name in enumerate(config.learners):
            rec = {"learner": name, "error": None}
            tim = {"learner": name, "fit_time": float("nan"), "rollout_time": float("nan")}
            try:
                learner = make_learner(name, random_state=subseed(seed, "learner", i),
                                       **dict(config.learner_kwargs.get(name, {})))
                t0 = time.perf_counter()
                learner.fit_demos(demo_set)
                tim["fit_time"] = time.perf_counter() - t0
                ro = rollout_learner(env, learner, seed=subseed(seed, "env"), name=name,
                                     settle_time=config.settle_time)
                tim["rollout_time"] = ro.rollout_time
                rec["metrics"] = ro.metrics(success_pos, threshold)
                rollouts[name] = ro
            except Exception as exc:  # noqa: BLE001 - a failing learner is a result, not a crash
                rec["metrics"] = _nan_metrics()
                rec["error"] = f"{type(exc).__name__}: {exc}"
                rec["traceback"] = traceback.format_exc(limit=6)
            records.append(rec)
            timing.append(tim)
        out: dict[str, Any] = {
            "seed": seed,
            "scenario": config.scenario,
            "n_demos": len(demos),
            "n_failed_demos": int(sum(bool(d.failed) for d in demos)),
            "mix": mix_info,
            "completion_threshold": threshold,
            "records": records,
            "timing": {"learners": timing, "demo_time": demo_time},
        }
        if keep_arrays:
            u = env.unwrapped
            rail = u.rail
            s = np.linspace(0.0, rail.length, 600)
            out["arrays"] = {
                "rail_points": np.asarray(rail.point(s)),
                "corridor_halfwidth": _corridor_halfwidth(spec),
                "demos": [_demo_arrays(d) for d in demos],
                "rollouts": {k: _rollout_arrays(v) for k, v in rollouts.items()},
            }
        if video_dir is not None and rollouts:
            out["videos"] = _write_videos(env, rollouts, Path(video_dir), config, render_rollout)
        out["timing"]["total"] = time.perf_counter() - t_start
        out["timing"]["cpu"] = time.process_time() - cpu_start
        return out
    finally:
        env.close()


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


def _write_videos(env, rollouts, video_dir: Path, config: EvalConfig, render_rollout) -> list[str]:
    from ringrail.eval.video import side_by_side, write_video

    fps = config.video_fps or 1.0 / (env.unwrapped.dt * config.frame_stride)
    streams, names = [], []
    for name, ro in rollouts.items():
        frames = render_rollout(env, ro, frame_stride=config.frame_stride, label=name)
        write_video(video_dir / f"{name}.mp4", frames, fps)
        names.append(f"{name}.mp4")
        streams.append(frames)
    if len(streams) > 1:
        write_video(video_dir / "comparison.mp4", side_by_side(streams), fps)
        names.append("comparison.mp4")
    return names


# ---------------------------------------------------------------------------- many seeds

_PRELOAD = ("ringrail.eval.evaluate", "ringrail.eval.rollout", "ringrail.envs.ring_rail_v0", "ringrail.demos",
            "ringrail.learners", "gymnasium", "sklearn.mixture", "scipy.optimize", "threadpoolctl")


def _init_worker() -> None:
    # One BLAS/OpenMP thread per process: --jobs is the parallelism, and a fixed thread
    # count keeps floating-point reductions identical whatever --jobs is.
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)


def _run_task(task: tuple) -> dict:
    config, seed, kwargs = task
    return evaluate_seed(config, seed, **kwargs)


def run_tasks(tasks: Sequence[tuple[EvalConfig, int, dict]], jobs: int = 1, progress: bool = True,
              desc: str = "seeds") -> list[dict]:
    """Run ``evaluate_seed(config, seed, **kwargs)`` for every task, in order of ``tasks``.

    Args:
        tasks: (config, seed, kwargs) triples.
        jobs: number of worker processes; 1 runs in this process.
        progress: show a tqdm progress bar (on stderr).
        desc: the bar's label.

    Returns:
        The per-seed dicts, in the order of ``tasks`` (not of completion).
    """
    from tqdm.auto import tqdm

    if not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be a positive integer, got {jobs!r}")
    results: list[dict | None] = [None] * len(tasks)
    bar = tqdm(total=len(tasks), desc=desc, unit="seed", disable=not progress, dynamic_ncols=True)
    try:
        if jobs == 1 or len(tasks) <= 1:
            from threadpoolctl import threadpool_limits

            with threadpool_limits(1):
                for i, task in enumerate(tasks):
                    results[i] = _run_task(task)
                    bar.update(1)
        else:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor, as_completed

            # forkserver/spawn: a fresh interpreter per worker, so no MuJoCo or GL state
            # is inherited from the parent; each worker builds its own environment.
            method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
            ctx = mp.get_context(method)
            if method == "forkserver":
                # Import the heavy modules once in the fork server (no GL context or
                # threads exist yet), so that each worker starts in a fraction of a second.
                ctx.set_forkserver_preload(list(_PRELOAD))
            with ProcessPoolExecutor(max_workers=min(jobs, len(tasks)), mp_context=ctx,
                                     initializer=_init_worker) as pool:
                futures = {pool.submit(_run_task, task): i for i, task in enumerate(tasks)}
                for fut in as_completed(futures):
                    results[futures[fut]] = fut.result()
                    bar.update(1)
    finally:
        bar.close()
    return results  # type: ignore[return-value]


def _validate_seeds(seeds: Sequence[int]) -> list[int]:
    seeds = list(seeds)
    if not seeds:
        raise ValueError("seeds must not be empty")
    for s in seeds:
        if not isinstance(s, (int, np.integer)) or s < 0:
            raise ValueError(f"seeds must be non-negative integers, got {s!r}")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must not repeat, got {seeds!r}")
    return [int(s) for s in seeds]


def check_inputs(config: EvalConfig) -> None:
    """Fail before any seed runs on what would otherwise fail in every seed.

    Checks that every learner name is registered, that each learner's constructor accepts
    its ``learner_kwargs`` (a wrong keyword would otherwise turn into a recorded error,
    hence a "failed" rollout, in every seed) and that the ``demos`` file exists. Values
    of hyper-parameters are validated by the learners' ``fit``, as their contract says.

    Raises:
        ValueError: an unknown learner, kwargs for a learner that is not evaluated, or
            kwargs a learner does not take.
        FileNotFoundError: ``config.demos`` is not a file.
    """
    from ringrail.learners import make_learner

    unknown = sorted(set(config.learner_kwargs) - set(config.learners))
    if unknown:
        raise ValueError(f"learner_kwargs names learners that are not evaluated: {unknown!r}")
    for name in config.learners:
        kwargs = config.learner_kwargs.get(name, {})
        if not isinstance(kwargs, dict):
            raise ValueError(f"learner_kwargs[{name!r}] must be a dict, got {kwargs!r}")
        try:
            make_learner(name, random_state=0, **kwargs)  # ValueError for an unknown name
        except TypeError as exc:
            raise ValueError(f"learner_kwargs[{name!r}] = {kwargs!r} is not accepted by {name!r}: {exc}") from None
    if config.demos is not None and not Path(config.demos).is_file():
        raise FileNotFoundError(f"demos file {os.fspath(config.demos)!r} does not exist")


def collect_results(config: EvalConfig, seed_results: Sequence[dict], jobs: int, wall_time: float) -> dict:
    """Assemble the ``results.json`` dict from per-seed outputs."""
    import ringrail
    from ringrail.eval.aggregate import aggregate_records, paired_success, summarise
    from ringrail.eval.report import SCHEMA

    records, timing_rows, mixes = [], [], []
    for sr in seed_results:
        for rec in sr["records"]:
            row = {"scenario": sr.get("scenario", config.scenario), "seed": sr["seed"], "learner": rec["learner"],
                   "n_demos": sr["n_demos"], "n_failed_demos": sr["n_failed_demos"], "metrics": rec["metrics"]}
            if rec.get("error"):
                row["error"] = rec["error"]
            records.append(row)
        for tim in sr["timing"]["learners"]:
            timing_rows.append({"seed": sr["seed"], **tim})
        if sr.get("mix"):
            mixes.append({"seed": sr["seed"], **sr["mix"]})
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
                paired[f"{ref} vs {other}"] = {"a": ref, "b": other, **paired_success(records, ref, other)}
    fit_time = {name: summarise(t["fit_time"] for t in timing_rows if t["learner"] == name) for name in summary}
    roll_time = {name: summarise(t["rollout_time"] for t in timing_rows if t["learner"] == name) for name in summary}
    results = {
        "schema": SCHEMA,
        "ringrail_version": ringrail.__version__,
        "config": config.to_dict() | {"rail_name": _rail_name(config)},
        "seeds": [sr["seed"] for sr in seed_results],
        "completion_threshold": seed_results[0].get("completion_threshold") if seed_results else None,
        "records": records,
        "summary": summary,
        "paired": paired,
        "timing": {
            "jobs": jobs,
            "wall_time": wall_time,
            "seconds_per_seed": wall_time / max(1, len(seed_results)),
            "machine": machine_description(),
            "fit_time": fit_time,
            "rollout_time": roll_time,
            "demo_time": summarise(sr["timing"]["demo_time"] for sr in seed_results),
            "per_seed": timing_rows,
        },
    }
    if mixes:
        results["mix"] = mixes
    return results


def _rail_name(config: EvalConfig) -> str:
    if config.rail is not None:
        return str(config.rail.get("name", "custom"))
    if config.demos is not None:
        return f"from {Path(config.demos).name}"
    return "default"


def run_evaluation(config: EvalConfig, seeds: Sequence[int], out_dir: str | os.PathLike, *, jobs: int = 1,
                   video: bool = True, figures: bool = True, progress: bool = True,
                   log: Callable[[str], None] | None = None) -> dict:
    """Evaluate ``config`` over ``seeds`` and write every artefact into ``out_dir``.

    Figures and videos show the first seed. Files: ``results.json``, ``results.csv``,
    ``report.md``, ``fig_paths.png`` (the study's Fig. 7), ``fig_quaternion.png``
    (Fig. 8), ``fig_rpy.png`` (Figs. 9–11), ``fig_clearance.png``, ``fig_success_rate.png``
    and, with ``video``, ``videos/<learner>.mp4`` and ``videos/comparison.mp4``.

    Returns:
        The results dict written to ``results.json``.

    Raises:
        ValueError, FileNotFoundError: bad seeds or inputs (:func:`check_inputs`), before
            any seed runs.
    """
    from ringrail.eval import plots, report

    seeds = _validate_seeds(seeds)
    check_inputs(config)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    first_kwargs = {"keep_arrays": figures, "video_dir": os.fspath(out / "videos") if video else None}
    tasks = [(config, s, first_kwargs if i == 0 else {}) for i, s in enumerate(seeds)]
    t0 = time.perf_counter()
    seed_results = run_tasks(tasks, jobs=jobs, progress=progress, desc=f"evaluate {config.scenario}")
    wall = time.perf_counter() - t0
    results = collect_results(config, seed_results, jobs, wall)
    report.write_json(out / "results.json", results)
    report.write_csv(out / "results.csv", results["records"], METRIC_NAMES)
    fig_names: list[str] = []
    arrays = seed_results[0].get("arrays")
    if figures and arrays:
        fig_names = plots.save_all(out, arrays["rail_points"], arrays["demos"], arrays["rollouts"],
                                   results["summary"], arrays["corridor_halfwidth"], prefix="fig_")
    videos = [f"videos/{v}" for v in seed_results[0].get("videos", [])]
    report.write_report(out / "report.md", results, figures=fig_names, videos=videos)
    if log:
        log(f"wrote {out / 'results.json'}, results.csv, report.md, {len(fig_names)} figures, {len(videos)} videos")
    return results
