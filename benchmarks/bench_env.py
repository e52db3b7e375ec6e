"""Benchmark RingRail-v0: construction time, env steps/s, real-time factor, step and execute
overhead over raw physics, Gymnasium Reacher-v5 for reference, and off-screen rendering fps.

Run:  python benchmarks/bench_env.py [--steps 1000] [--trials 5]

Pins itself to one CPU core (rendering excepted). Env steps and raw physics are timed in
adjacent chunks of 100 steps, so that a busy shared machine slows both alike: each chunk
of env steps is replayed with raw ``mj_step`` calls from the same start state with the
same controls (the very same substeps). Medians and best chunks are printed (the best
chunk is the least disturbed measurement, as ``timeit`` recommends).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time

import numpy as np


def machine() -> str:
    cpu = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    import gymnasium
    import mujoco

    return (
        f"{cpu}; {os.cpu_count()} logical cores; {platform.system()} {platform.machine()}; "
        f"Python {platform.python_version()}; mujoco {mujoco.__version__}; "
        f"gymnasium {gymnasium.__version__}; "
        f"MUJOCO_GL={os.environ.get('MUJOCO_GL', '')}"
    )


def teleop_actions(env, n: int, seed: int, speed: float = 0.015) -> np.ndarray:
    """Teleoperation-like delta actions: follow the centreline at ``speed`` m/s (wrapping
    back to the start), plus small seeded jitter, as an operator would command."""
    from ringrail.geometry.rotations import quat_conj, quat_mul, quat_to_rotvec

    rail = env.rail
    span = rail.s_end - rail.s_start
    s = rail.s_start + (np.arange(n + 1) * speed * env.dt) % span
    poses = rail.threaded_pose(s)
    dpos = np.diff(poses[:, :3], axis=0) / env.max_delta_pos
    drot = quat_to_rotvec(quat_mul(poses[1:, 3:], quat_conj(poses[:-1, 3:]))) / env.max_delta_rot
    a = np.concatenate([dpos, drot], axis=1)
    wrap = np.diff(s) < 0
    a[wrap] = 0.0  # (the wrap-around step is replaced by a reset in the benchmark)
    # Jitter as the difference of bounded noise: the commanded pose wobbles by ~0.1 mm
    # and ~5 mrad about the path instead of drifting away from it.
    rng = np.random.default_rng(seed)
    wobble = (
        rng.normal(0.0, 1.0, (n + 1, 6))
        * np.r_[[1e-4 / env.max_delta_pos] * 3, [5e-3 / env.max_delta_rot] * 3]
    )
    a += np.diff(wobble, axis=0)
    return np.clip(a, -1, 1).astype(np.float32), wrap


def bench_env(steps: int, trials: int, chunk: int = 100) -> dict:
    """Time env steps and raw physics in adjacent chunks, so both see the same load.

    Each chunk of ``chunk`` env steps is followed at once by the same physics replayed
    with raw ``mj_step`` calls: the state at the chunk's start restored, then for each
    env step its controls written and ``frame_skip`` steps taken (the same substeps
    from the same state); then the env's own end state is restored. The per-chunk ratio
    is the overhead.
    """
    import mujoco

    from ringrail.envs.ring_rail_v0 import RingRailEnv

    env = RingRailEnv()
    m, d = env.model, env.data
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    start, end = (np.empty(mujoco.mj_stateSize(m, spec)) for _ in range(2))
    acts, wrap = teleop_actions(env, steps, 0)
    env_t, phys_t, zero_t, ratios = [], [], [], []
    zero = np.zeros(6, dtype=np.float32)
    controls: list[np.ndarray] = []
    elapsed = 0.0

    def replay() -> None:
        # Raw physics: the same substeps from the same state, then back to the env's.
        nonlocal elapsed
        n = len(controls)
        if n == 0:
            return
        mujoco.mj_getState(m, d, end, spec)
        mujoco.mj_setState(m, d, start, spec)
        t0 = time.perf_counter()
        for ctrl in controls:
            d.ctrl[:] = ctrl
            for _ in range(env.frame_skip):
                mujoco.mj_step(m, d)
        phys = (time.perf_counter() - t0) / (n * env.frame_skip)
        mujoco.mj_setState(m, d, end, spec)
        env_t.append(elapsed / n)
        phys_t.append(phys)
        ratios.append((elapsed / n) / (env.frame_skip * phys))
        controls.clear()
        elapsed = 0.0

    contacts, n_steps = 0, 0
    for trial in range(trials):
        env.reset(seed=trial, options={"init_noise": 0.0})
        mujoco.mj_getState(m, d, start, spec)
        for a, w in zip(acts, wrap):
            if w or len(controls) == chunk:
                replay()
                if w:  # the wrap-around step is a reset
                    env.reset(seed=trial, options={"init_noise": 0.0})
                mujoco.mj_getState(m, d, start, spec)
                if w:
                    continue
            t0 = time.perf_counter()
            info = env.step(a)[4]
            elapsed += time.perf_counter() - t0
            controls.append(d.ctrl.copy())
            contacts += info["contact"]
            n_steps += 1
        replay()
        env.reset(seed=trial)
        t0 = time.perf_counter()
        for _ in range(chunk):
            env.step(zero)
        zero_t.append((time.perf_counter() - t0) / chunk)
    env.close()
    return {
        "dt": env.dt,
        "frame_skip": env.frame_skip,
        "step_s": statistics.median(env_t),
        "step_min_s": min(env_t),
        "zero_step_s": statistics.median(zero_t),
        "mj_step_s": statistics.median(phys_t),
        "mj_step_min_s": min(phys_t),
        "overhead": statistics.median(ratios),
        "overhead_quartiles": statistics.quantiles(ratios, n=4),
        "contact_steps": int(contacts),
        "total_steps": n_steps,
    }


def bench_construct(n: int = 5) -> tuple[float, float]:
    """Seconds to build the default-rail env: the first in this process (scene compiled,
    reachability checked) and the median of the next ``n`` (scene from the cache)."""
    from ringrail.envs.ring_rail_v0 import RingRailEnv

    t0 = time.perf_counter()
    RingRailEnv().close()
    first = time.perf_counter() - t0
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        RingRailEnv().close()
        times.append(time.perf_counter() - t0)
    return first, statistics.median(times)


def bench_execute(trials: int, speed: float = 0.015) -> dict:
    """``execute`` of the whole default rail at ``speed`` m/s against raw ``mj_step`` calls
    from the same start state (adjacent, so both see the same load): the same number of
    substeps replaying the controls the rollout applied (the same physics), and, as before,
    free-running with the arm's reset controls."""
    from unittest import mock

    import mujoco

    from ringrail.envs import arm as arm_module
    from ringrail.envs.ring_rail_v0 import RingRailEnv

    env = RingRailEnv(action_mode="pose")
    r = env.rail
    n = int((r.s_end - r.s_start) / (speed * env.dt))
    traj = r.threaded_pose(np.linspace(r.s_start, r.s_end, n))
    m, d = env.model, env.data
    # One untimed run records the controls the rollout applies (one row per substep).
    rollout = arm_module.mj_rollout.rollout
    with mock.patch.object(arm_module.mj_rollout, "rollout", wraps=rollout) as spy:
        env.reset(seed=0, options={"init_noise": 0.0})
        env.execute(traj)
    periods = spy.call_args.args[3][:: env.frame_skip]  # constant within a control period
    ex_t, replay_t, free_t = [], [], []
    for _ in range(trials):
        env.reset(seed=0, options={"init_noise": 0.0})
        t0 = time.perf_counter()
        env.execute(traj)
        ex_t.append(time.perf_counter() - t0)
        env.reset(seed=0, options={"init_noise": 0.0})
        t0 = time.perf_counter()
        for ctrl in periods:
            d.ctrl[:] = ctrl
            for _ in range(env.frame_skip):
                mujoco.mj_step(m, d)
        replay_t.append(time.perf_counter() - t0)
        env.reset(seed=0, options={"init_noise": 0.0})
        t0 = time.perf_counter()
        for _ in range(n * env.frame_skip):
            mujoco.mj_step(m, d)
        free_t.append(time.perf_counter() - t0)
    env.close()
    ratios = [a / b for a, b in zip(ex_t, replay_t)]
    free_ratios = [a / b for a, b in zip(ex_t, free_t)]
    return {
        "steps": n,
        "execute_s": statistics.median(ex_t),
        "mj_step_s": statistics.median(replay_t),
        "free_s": statistics.median(free_t),
        "overhead": statistics.median(ratios),
        "overhead_min": min(ratios),
        "free_overhead": statistics.median(free_ratios),
    }


def bench_reacher(steps: int, trials: int) -> float:
    import gymnasium as gym

    env = gym.make("Reacher-v5")
    env.reset(seed=0)
    env.action_space.seed(0)
    acts = [env.action_space.sample() for _ in range(steps)]
    rates = []
    for _ in range(trials):
        env.reset(seed=0)
        t0 = time.perf_counter()
        for a in acts:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        rates.append(steps / (time.perf_counter() - t0))
    env.close()
    return statistics.median(rates)


def bench_render(
    quality: str, frames: int, camera: str = "overhead", chunk: int = 20
) -> tuple[float, float]:
    """Frames per second at 640x480: (median over chunks, best chunk)."""
    from ringrail.envs.ring_rail_v0 import RingRailEnv

    env = RingRailEnv(
        render_mode="rgb_array", width=640, height=480, render_quality=quality, camera=camera
    )
    env.reset(seed=0)
    env.render()  # GL context creation is not part of the frame rate
    rates = []
    for _ in range(max(1, frames // chunk)):
        t0 = time.perf_counter()
        for _ in range(chunk):
            env.render()
        rates.append(chunk / (time.perf_counter() - t0))
    env.close()
    return statistics.median(rates), max(rates)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=1000, help="env steps per trial")
    p.add_argument("--trials", type=int, default=5)
    p.add_argument("--frames", type=int, default=200, help="frames per render measurement")
    p.add_argument("--no-pin", action="store_true", help="do not pin to one core")
    args = p.parse_args(argv)
    if not args.no_pin and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    import ringrail  # noqa: F401  (headless GL selection, env registration)

    print(f"machine: {machine()}")
    print(f"pinned to one core: {not args.no_pin}")
    with open("/proc/loadavg") as f:
        print(f"load average at start: {' '.join(f.read().split()[:3])}")
    first, cached = bench_construct()
    print(
        f"construction, default rail: {first:.3f} s first in the process, "
        f"{cached:.3f} s median after (scene cached)"
    )
    r = bench_env(args.steps, args.trials)
    print(
        f"RingRail-v0, delta actions following the rail at 1.5 cm/s with jitter "
        f"({r['total_steps']} steps, {r['contact_steps']} with contact):"
    )
    print(
        f"  env: {1 / r['step_s']:.0f} steps/s median ({r['step_s'] * 1e6:.0f} us/step), "
        f"{1 / r['step_min_s']:.0f} steps/s best chunk; "
        f"holding still {r['zero_step_s'] * 1e6:.0f} us/step"
    )
    print(
        f"  real-time factor (dt = {r['dt']:.3f} s): {r['dt'] / r['step_s']:.0f}x median, "
        f"{r['dt'] / r['step_min_s']:.0f}x best chunk"
    )
    print(
        f"  raw mj_step on the same model: {r['mj_step_s'] * 1e6:.1f} us median, "
        f"{r['mj_step_min_s'] * 1e6:.1f} us best; "
        f"frame_skip = {r['frame_skip']}"
    )
    q = r["overhead_quartiles"]
    print(
        f"  overhead = env step / (frame_skip x mj_step): {r['overhead']:.2f}x median of "
        "adjacent chunks "
        f"(quartiles {q[0]:.2f}-{q[2]:.2f})"
    )
    x = bench_execute(args.trials)
    print(
        f"execute(whole default rail at 1.5 cm/s, {x['steps']} steps): "
        f"{x['execute_s'] * 1e3:.0f} ms median; "
        f"raw mj_step x {x['steps']} x frame_skip from the same state replaying its "
        f"controls: {x['mj_step_s'] * 1e3:.0f} ms; "
        f"overhead {x['overhead']:.2f}x median, {x['overhead_min']:.2f}x best trial"
    )
    print(
        f"  against free-running raw mj_steps (arm holding its reset pose): "
        f"{x['free_s'] * 1e3:.0f} ms; overhead {x['free_overhead']:.2f}x median"
    )
    reacher = bench_reacher(args.steps, args.trials)
    print(f"Gymnasium Reacher-v5 (same run, same core): {reacher:.0f} steps/s")
    if not args.no_pin and hasattr(os, "sched_setaffinity"):
        # Mesa's llvmpipe rasterises with one thread per core: let it use them all.
        os.sched_setaffinity(0, set(range(os.cpu_count() or 1)))
        print(f"rendering unpinned ({os.cpu_count()} cores available to Mesa llvmpipe)")
    for quality in ("fast", "high"):
        med, best = bench_render(
            quality, args.frames if quality == "fast" else max(20, args.frames // 5)
        )
        print(
            f"render 640x480, overhead camera, quality={quality}: {med:.1f} fps median, "
            f"{best:.1f} fps best chunk"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
