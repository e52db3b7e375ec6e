"""Rotation paths compared: ringrail.rotations (scalar and vectorised), scipy, MuJoCo.

Prints, per operation, the median time of one call on one rotation (the control loop's
case) and per rotation on a stack of N (the learners' and the env's trajectory case).
Run:  python benchmarks/bench_rotations.py [--n 10000] [--repeat 7]
Quote the machine and its load (``uptime``) with the figures.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import timeit

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ringrail import rotations as R


def _median_seconds(fn, number: int, repeat: int) -> float:
    return statistics.median(timeit.repeat(fn, number=number, repeat=repeat)) / number


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10_000, help="stack size (default 10000)")
    parser.add_argument("--repeat", type=int, default=7, help="timing repeats (default 7)")
    args = parser.parse_args()

    rng = np.random.default_rng(0)
    qs = rng.normal(size=(args.n, 4))
    qs /= np.linalg.norm(qs, axis=1, keepdims=True)
    ps = qs[::-1].copy()
    vs = rng.normal(size=(args.n, 3))
    q, p, v = qs[0], ps[0], vs[0]
    out4, out3, out9 = np.empty(4), np.empty(3), np.empty(9)
    rq, rp = Rotation.from_quat(q, scalar_first=True), Rotation.from_quat(p, scalar_first=True)
    rqs = Rotation.from_quat(qs, scalar_first=True)
    rps = Rotation.from_quat(ps, scalar_first=True)

    def mju_mul():
        res = np.empty(4)  # as a caller must: mju_* write into a given array
        mujoco.mju_mulQuat(res, q, p)
        return res

    def mju_from_rotvec():
        angle = float(np.linalg.norm(v))
        res = np.empty(4)
        mujoco.mju_axisAngle2Quat(res, v / angle, angle)
        return res

    def mju_to_rotvec():
        res = np.empty(3)
        mujoco.mju_quat2Vel(res, q, 1.0)
        return res

    def mju_to_mat():
        res = np.empty(9)
        mujoco.mju_quat2Mat(res, q)
        return res

    single = {
        "quat_mul": {
            "ringrail": lambda: R.quat_mul(q, p),
            "scipy": lambda: (rq * rp).as_quat(scalar_first=True),
            "mujoco": mju_mul,
        },
        "rotvec_to_quat": {
            "ringrail": lambda: R.rotvec_to_quat(v),
            "scipy": lambda: Rotation.from_rotvec(v).as_quat(scalar_first=True),
            "mujoco": mju_from_rotvec,
        },
        "quat_to_rotvec": {
            "ringrail": lambda: R.quat_to_rotvec(q),
            "scipy": lambda: Rotation.from_quat(q, scalar_first=True).as_rotvec(),
            "mujoco": mju_to_rotvec,
        },
        "quat_to_mat": {
            "ringrail": lambda: R.quat_to_mat(q),
            "scipy": lambda: Rotation.from_quat(q, scalar_first=True).as_matrix(),
            "mujoco": mju_to_mat,
        },
        "quat_slerp": {
            "ringrail": lambda: R.quat_slerp(q, p, 0.3),
            "scipy": lambda: Slerp([0, 1], Rotation.concatenate([rq, rp]))(0.3),
            "mujoco": None,
        },
    }
    stacked = {
        "quat_mul": {
            "ringrail": lambda: R.quat_mul(qs, ps),
            "scipy": lambda: (rqs * rps).as_quat(scalar_first=True),
        },
        "rotvec_to_quat": {
            "ringrail": lambda: R.rotvec_to_quat(vs),
            "scipy": lambda: Rotation.from_rotvec(vs).as_quat(scalar_first=True),
        },
        "quat_to_rotvec": {
            "ringrail": lambda: R.quat_to_rotvec(qs),
            "scipy": lambda: Rotation.from_quat(qs, scalar_first=True).as_rotvec(),
        },
        "quat_to_mat": {
            "ringrail": lambda: R.quat_to_mat(qs),
            "scipy": lambda: Rotation.from_quat(qs, scalar_first=True).as_matrix(),
        },
        "quat_slerp": {
            "ringrail": lambda: R.quat_slerp(qs, ps, np.full(args.n, 0.3)),
            "scipy": None,  # scipy's Slerp interpolates one sequence, not N pairs
        },
    }
    del out4, out3, out9

    print(
        f"machine: {platform.machine()} {platform.processor() or ''} {os.cpu_count()} cpus, "
        f"load {os.getloadavg()[0]:.2f}; numpy {np.__version__}, mujoco {mujoco.__version__}"
    )
    print(f"\none rotation, us per call (median of {args.repeat})")
    print(f"{'operation':<16}{'ringrail':>10}{'scipy':>10}{'mujoco':>10}{'scipy/rr':>10}")
    for op, paths in single.items():
        t = {
            k: (_median_seconds(f, 2000, args.repeat) * 1e6 if f else None)
            for k, f in paths.items()
        }
        cells = "".join(
            f"{t[k]:>10.2f}" if t[k] is not None else f"{'-':>10}"
            for k in ("ringrail", "scipy", "mujoco")
        )
        print(f"{op:<16}{cells}{t['scipy'] / t['ringrail']:>10.1f}")
    print(f"\nstack of N={args.n}, ns per rotation (median of {args.repeat})")
    print(f"{'operation':<16}{'ringrail':>10}{'scipy':>10}{'scipy/rr':>10}")
    for op, paths in stacked.items():
        t = {
            k: (_median_seconds(f, 5, args.repeat) * 1e9 / args.n if f else None)
            for k, f in paths.items()
        }
        sc = (
            f"{t['scipy']:>10.1f}{t['scipy'] / t['ringrail']:>10.2f}"
            if t["scipy"]
            else (f"{'-':>10}{'-':>10}")
        )
        print(f"{op:<16}{t['ringrail']:>10.1f}{sc}")


if __name__ == "__main__":
    main()
