"""Demonstration sets cached on disk, and learners scored on them by rollout.

Shared by ``tune_learners.py`` and ``bench_failures.py``. A scenario's demonstration set
for one seed is built exactly as ``ringrail evaluate``/``ringrail sweep`` build it (same
sub-seeds, :func:`ringrail.eval.sweep.mixed_demo_set` for mixes), saved once as HDF5 under
``cache_dir`` and scored with :func:`ringrail.eval.evaluate.evaluate_seed` on the loaded
file, so tuning several settings of a learner collects the demonstrations only once.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class RingScenario:
    """One evaluation scenario of the ring task.

    Attributes:
        operator: teleoperator preset.
        n_failed: exact number of failed demonstrations (a "mix"), or None: as they come.
        rail_seed: ``RailSpec.random(random_state=rail_seed)`` for an int, a named rail
            (``"family:difficulty:seed"``, e.g. ``"omega:easy:1000"``) for a string, or
            None for the default rail.
        n_demos: demonstrations per set.
    """

    operator: str = "study"
    n_failed: int | None = None
    rail_seed: int | str | None = None
    n_demos: int = 5

    @property
    def label(self) -> str:
        what = (
            f"mix {self.n_failed}/{self.n_demos} ({self.operator})"
            if self.n_failed is not None
            else f"operator {self.operator}"
        )
        return what + ("" if self.rail_seed is None else f", rail {self.rail_seed}")

    def key(self) -> str:
        text = json.dumps([self.operator, self.n_failed, self.rail_seed, self.n_demos])
        return hashlib.sha1(text.encode()).hexdigest()[:12]


def rail_arg(text: str) -> int | str:
    """A command-line rail: digits are a ``RailSpec.random`` seed, anything else a name."""
    return int(text) if text.isdigit() else text


def _rail_dict(rail_seed):
    from ringrail.geometry import RailSpec, as_rail_spec

    if rail_seed is None:
        return None
    if isinstance(rail_seed, str):
        return as_rail_spec(rail_seed).to_dict()
    return RailSpec.random(random_state=rail_seed).to_dict()


def demo_file(scenario: RingScenario, seed: int, cache_dir) -> Path:
    """The scenario's demonstration set for ``seed``, collected once and cached.

    Returns:
        Path of the HDF5 file (written atomically by ``save_demos``).
    """
    from ringrail.demos import save_demos
    from ringrail.eval.evaluate import EvalConfig, _make_env, _rail_spec, scenario_demo_set

    path = Path(cache_dir) / f"{scenario.key()}_{seed}.h5"
    if path.exists():
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    config = EvalConfig(
        operator=scenario.operator,
        n_failed=scenario.n_failed,
        n_demos=scenario.n_demos,
        rail=_rail_dict(scenario.rail_seed),
    )
    # The env and the set of ringrail.eval.evaluate.evaluate_seed, by the same code.
    env = _make_env(config, _rail_spec(config), render=False)
    try:
        demo_set, _ = scenario_demo_set(config, env, seed)
    finally:
        env.close()
    save_demos(demo_set, path)
    return path


def score(scenario: RingScenario, seed: int, learners: dict[str, dict], cache_dir) -> list[dict]:
    """Fit and roll out each learner on the cached set of (scenario, seed).

    Args:
        learners: label -> {"name": registered learner, "kwargs": hyper-parameters}.

    Returns:
        One record per label: ``label``, ``learner``, ``success``, ``min_clearance`` (m),
        ``n_failed_demos``, ``error``.
    """
    from ringrail.eval.evaluate import EvalConfig, evaluate_seed

    path = demo_file(scenario, seed, cache_dir)
    out = []
    for label, spec in learners.items():
        cfg = EvalConfig(
            learners=(spec["name"],),
            demos=str(path),
            learner_kwargs={spec["name"]: dict(spec.get("kwargs", {}))},
        )
        res = evaluate_seed(cfg, seed).to_dict()
        rec = res["records"][0]
        out.append(
            {
                "label": label,
                "learner": spec["name"],
                "seed": seed,
                "scenario": scenario.label,
                "success": float(rec["metrics"]["success"]),
                "min_clearance": float(rec["metrics"].get("min_clearance", float("nan"))),
                "n_failed_demos": res["n_failed_demos"],
                "error": rec["error"],
            }
        )
    return out
