"""Grid files (TOML) for ``ringrail sweep --grid`` and ``ringrail tune``.

A grid spans scenarios as the Cartesian product of its ``[axes]``::

    seeds = "0:20"  # optional: "A:B" (A..B-1) or a list; default --seeds
    [base]  # optional: EvalConfig fields shared by every scenario
    learners = ["gmm", "proposed"]
    n_demos = 5
    [axes]  # every axis is a non-empty list
    rail = ["default", "rails/s_bend.json"]  # names as_rail_spec accepts, or JSON files
    operator = ["study", "novice"]  # teleoperator presets
    n_failed = [0, 2, 5]  # demo mixes: failed demos of n_demos
    gmm.n_components = [10, 20]  # a learner's hyper-parameter

and ``ringrail tune LEARNER`` searches the hyper-parameters of LEARNER listed under
``[tune]``, each a non-empty list of values::

    [tune]
    n_components = [10, 20, 40]

with the same optional ``[base]`` and ``rail``/``operator``/``n_failed``/``n_demos``
entries of ``[axes]`` held fixed (one value each); its seeds come from ``--dev-seeds``.
A file may instead hold one ``[tune.NAME]`` table per learner (``[tune.gmm]``,
``[tune.proposed]``; the older form): ``tune LEARNER`` then uses LEARNER's table.
``sweep`` ignores a ``[tune]`` table.

Every problem is a :class:`~ringrail.errors.GridFileError` naming the file and the key,
raised before anything runs; each scenario is then checked like any other configuration
(:func:`~ringrail.eval.evaluate.check_inputs`).
"""

from __future__ import annotations

import itertools
import os
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ringrail.errors import GridFileError, RingRailError

__all__ = ["Grid", "load_grid", "load_tune_grid", "read_toml"]

_TOP = {"seeds", "base", "axes", "tune"}
_AXES = ("rail", "operator", "n_failed", "n_demos")
_BASE = {
    "learners",
    "n_demos",
    "operator",
    "rail",
    "end_tolerance",
    "completion_threshold",
    "settle_time",
    "learner_kwargs",
}


@dataclass(frozen=True)
class Grid:
    """What a grid file describes.

    Attributes:
        base: the command line's EvalConfig with the file's ``[base]`` applied.
        scenarios: one EvalConfig per point of the grid, labelled by its axis values.
        seeds: the file's seeds, or None to use the command line's.
    """

    base: Any
    scenarios: list
    seeds: list[int] | None


def read_toml(path: str | os.PathLike) -> dict[str, Any]:
    """The TOML file as a dict (``GridFileError`` naming the file on any problem)."""
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python 3.10
        import tomli as tomllib
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise GridFileError(f"grid file {os.fspath(p)!r} does not exist") from None
    except IsADirectoryError:
        raise GridFileError(f"grid file {os.fspath(p)!r} is a directory") from None
    except tomllib.TOMLDecodeError as exc:
        raise GridFileError(f"grid file {os.fspath(p)!r} is not valid TOML: {exc}") from None


def _seeds(value: Any, where: str) -> list[int]:
    if isinstance(value, str):
        try:
            a, b = (int(v) for v in value.split(":"))
        except ValueError:
            raise GridFileError(
                f"{where}: seeds must be 'A:B' or a list of integers, got {value!r}"
            ) from None
        if not 0 <= a < b:
            raise GridFileError(f"{where}: seeds 'A:B' needs 0 <= A < B, got {value!r}")
        return list(range(a, b))
    if (
        isinstance(value, list)
        and value
        and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in value)
    ):
        if len(set(value)) != len(value):
            raise GridFileError(f"{where}: seeds must not repeat, got {value!r}")
        return list(value)
    raise GridFileError(
        f"{where}: seeds must be 'A:B' or a non-empty list of non-negative integers, got {value!r}"
    )


def _rail(value: Any, where: str, base_dir: Path) -> dict:
    """A rail entry (what ``--rail`` takes; JSON paths relative to the grid file) as a dict."""
    from ringrail.geometry import as_rail_spec

    if isinstance(value, str) and value.endswith(".json") and not Path(value).is_absolute():
        value = os.fspath(base_dir / value)
    try:
        return as_rail_spec(value, "rail").to_dict()
    except (RingRailError, ValueError, TypeError) as exc:
        raise GridFileError(f"{where}: {exc}") from None


def _base(data: dict, where: str, config, base_dir: Path):
    base = data.get("base", {})
    if not isinstance(base, dict):
        raise GridFileError(f"{where}: [base] must be a table, got {base!r}")
    unknown = sorted(set(base) - _BASE)
    if unknown:
        raise GridFileError(
            f"{where}: [base] has unknown keys {unknown!r}; allowed: {sorted(_BASE)!r}"
        )
    fields = dict(base)
    if "learners" in fields:
        fields["learners"] = tuple(fields["learners"])
    if "rail" in fields:
        fields["rail"] = _rail(fields["rail"], f"{where} [base] rail", base_dir)
    try:
        return replace(config, **fields)
    except (RingRailError, ValueError, TypeError) as exc:
        raise GridFileError(f"{where} [base]: {exc}") from None


def _check_top(data: dict, where: str, allowed: set[str]) -> None:
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise GridFileError(
            f"{where}: unknown top-level keys {unknown!r}; allowed: {sorted(allowed)!r}"
        )


def _axes(data: dict, where: str) -> dict[str, Any]:
    axes = data.get("axes", {})
    if not isinstance(axes, dict):
        raise GridFileError(f"{where}: [axes] must be a table, got {axes!r}")
    return axes


def _values(value: Any, where: str) -> list:
    if not isinstance(value, list) or not value:
        raise GridFileError(f"{where} must be a non-empty list, got {value!r}")
    return value


def load_grid(path: str | os.PathLike, config) -> Grid:
    """The scenarios of a ``sweep --grid`` file, built on ``config`` (the command line's).

    Raises:
        GridFileError: naming the file and the offending key, before anything runs.
    """
    from ringrail.eval.evaluate import check_inputs

    where = f"grid file {os.fspath(path)!r}"
    data = read_toml(path)
    _check_top(data, where, _TOP)  # a [tune] table is for ``ringrail tune`` and ignored here
    base_dir = Path(path).parent
    config = _base(data, where, config, base_dir)
    axes = _axes(data, where)
    names, lists = [], []
    for key, value in axes.items():
        if key in _AXES:
            vals = _values(value, f"{where}: axes.{key}")
            if key == "rail":
                vals = [(_rail(v, f"{where}: axes.rail", base_dir), v) for v in vals]
            names.append(key)
            lists.append(vals)
        elif isinstance(value, dict):  # a learner's hyper-parameters: gmm.n_components = [...]
            if key not in config.learners:
                raise GridFileError(
                    f"{where}: axes.{key} names a learner that is not evaluated "
                    f"(learners: {list(config.learners)!r})"
                )
            for param, pvals in value.items():
                names.append(f"{key}.{param}")
                lists.append(_values(pvals, f"{where}: axes.{key}.{param}"))
        else:
            raise GridFileError(
                f"{where}: unknown axis {key!r}; axes are {list(_AXES)!r} or "
                "<learner>.<hyper-parameter>"
            )
    scenarios = []
    for point in itertools.product(*lists) if lists else [()]:
        fields: dict[str, Any] = {}
        kwargs = {k: dict(v) for k, v in config.learner_kwargs.items()}
        label = []
        for name, value in zip(names, point):
            if name == "rail":
                fields["rail"], shown = value
                label.append(f"rail={shown}")
                continue
            label.append(f"{name}={value}")
            if "." in name:
                learner, param = name.split(".", 1)
                kwargs.setdefault(learner, {})[param] = value
            else:
                fields[name] = value
        try:
            scenario = replace(
                config, learner_kwargs=kwargs, scenario=", ".join(label) or "grid", **fields
            )
            check_inputs(scenario)
        except (RingRailError, ValueError, TypeError, FileNotFoundError) as exc:
            raise GridFileError(f"{where}: scenario {', '.join(label)!r}: {exc}") from None
        scenarios.append(scenario)
    seeds = _seeds(data["seeds"], where) if "seeds" in data else None
    return Grid(base=config, scenarios=scenarios, seeds=seeds)


def _tune_space(tune: Any, learner: str, where: str) -> dict[str, list]:
    """``[tune]``'s hyper-parameters of ``learner`` (or those of its ``[tune.LEARNER]``)."""
    if tune is None:
        raise GridFileError(
            f"{where}: no [tune] table; list {learner}'s hyper-parameters to search under "
            "[tune], e.g. n_components = [10, 20]"
        )
    if not isinstance(tune, dict):
        raise GridFileError(f"{where}: [tune] must be a table, got {tune!r}")
    if not tune:
        raise GridFileError(f"{where}: [tune] is empty; list {learner}'s hyper-parameters")
    sections = {k: v for k, v in tune.items() if isinstance(v, dict)}
    flat = {k: v for k, v in tune.items() if k not in sections}
    if flat and sections:
        raise GridFileError(
            f"{where}: [tune] mixes hyper-parameters ({sorted(flat)!r}) with per-learner "
            f"tables ({sorted(sections)!r}); the learner is named on the command line, so "
            "list its hyper-parameters directly under [tune]"
        )
    if flat:
        space, prefix = flat, "tune"
    elif learner in sections:  # the older form, one [tune.LEARNER] table per learner
        space, prefix = sections[learner], f"tune.{learner}"
    else:
        raise GridFileError(
            f"{where}: no hyper-parameters of {learner!r} to search: list them under [tune] "
            f"(the file's [tune] has tables for {sorted(sections)!r} only)"
        )
    if not space:
        raise GridFileError(f"{where}: [{prefix}] is empty; list {learner}'s hyper-parameters")
    return {k: _values(v, f"{where}: {prefix}.{k}") for k, v in space.items()}


def load_tune_grid(path: str | os.PathLike, learner: str, config) -> tuple[dict[str, list], Any]:
    """The search space of ``learner`` in a grid file's ``[tune]`` and the fixed configuration.

    Returns:
        (space, config): hyper-parameter → non-empty list of values, and ``config`` with
        the file's ``[base]`` and single-valued ``rail``/``operator`` axes applied.

    Raises:
        GridFileError: naming the file and the offending key.
    """
    where = f"grid file {os.fspath(path)!r}"
    data = read_toml(path)
    if "seeds" in data:
        raise GridFileError(f"{where}: seeds: tune takes its development seeds from --dev-seeds")
    _check_top(data, where, _TOP)
    config = _base(data, where, config, Path(path).parent)
    fixed = {}
    for key, value in _axes(data, where).items():
        if key not in ("rail", "operator", "n_failed", "n_demos"):
            raise GridFileError(
                f"{where}: axes.{key}: tune holds the scenario fixed; only rail, operator, "
                "n_failed and n_demos may be given (one value each)"
            )
        vals = _values(value, f"{where}: axes.{key}")
        if len(vals) != 1:
            raise GridFileError(f"{where}: axes.{key} must have one value for tune, got {vals!r}")
        fixed[key] = (
            _rail(vals[0], f"{where}: axes.rail", Path(path).parent) if key == "rail" else vals[0]
        )
    space = _tune_space(data.get("tune"), learner, where)
    try:
        config = replace(config, learners=(learner,), **fixed)
    except (RingRailError, ValueError, TypeError) as exc:
        raise GridFileError(f"{where}: {exc}") from None
    return space, config
