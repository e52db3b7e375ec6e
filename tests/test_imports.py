"""What each light entry point must not import, checked in one fresh interpreter.

Every check needs a process whose ``sys.modules`` has not seen the rest of the suite. One
child interpreter imports only ``ringrail`` itself (asserted free of every forbidden
module), then forks once per check (all at once), so each check starts from that clean state without
paying for a new interpreter and the package's own imports again.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from ringrail import cli

HEAVY = ("scipy", "matplotlib", "trimesh", "mujoco", "sklearn", "h5py")

# name -> (code run in the forked child, modules it must not import).
CHECKS: dict[str, tuple[str, tuple[str, ...]]] = {
    # Building the whole parser registers every command: that must stay light too.
    "ringrail --help": (
        "import contextlib, io, runpy\n"
        "sys.argv = ['ringrail', '--help']\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try:\n"
        "        runpy.run_module('ringrail', run_name='__main__')\n"
        "    except SystemExit as exc:\n"
        "        assert exc.code == 0, exc.code\n",
        HEAVY,
    ),
    **{f"import {m}": (f"import {m}", HEAVY) for m in cli.COMMAND_MODULES},
    "ringrail.rotations": ("import ringrail.rotations", ("mujoco", "scipy")),
    "a learner fits without the simulator": (
        "import numpy as np\n"
        "from ringrail.learners import make_learner\n"
        "x = np.random.default_rng(0).normal(size=(20, 2))\n"
        "make_learner('proposed', random_state=0).fit([x, x])\n",
        ("mujoco", "ringrail.envs", "ringrail.demos"),
    ),
    "rails are built and sampled without the simulator": (
        "import ringrail.geometry as g, ringrail.geometry.families as f\n"
        "g.Rail(g.RailSpec.default())\n"
        "f.sample('spatial', 'hard', 3)\n",
        ("mujoco",),
    ),
    "demo sets load without the simulator or plotting": (
        "import ringrail.demos, ringrail.demos.commands",
        ("mujoco", "ringrail.envs", "matplotlib"),
    ),
}
# A control: the driver must be able to see a forbidden import.
CONTROL = "(control: importing wave is seen)"

_DRIVER = r"""
import json, os, sys, traceback

checks = json.loads(sys.argv[1])
import ringrail  # shared by every check; it must itself be light

def found(forbidden):
    return sorted(
        m for m in sys.modules if any(m == f or m.startswith(f + ".") for f in forbidden)
    )

results = {}
every = sorted({f for _, forbidden in checks.values() for f in forbidden})
results["(the parent: import ringrail)"] = {"imported": found(every), "error": None}
children = {}
for name, (code, forbidden) in checks.items():  # all at once: they share the cores
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read)
        try:
            exec(compile(code, name, "exec"), {"sys": sys})
            report = {"imported": found(forbidden), "error": None}
        except BaseException:
            report = {"imported": [], "error": traceback.format_exc()}
        with os.fdopen(write, "w") as fh:
            json.dump(report, fh)
        os._exit(0)
    os.close(write)
    children[name] = (pid, read)
for name, (pid, read) in children.items():
    with os.fdopen(read) as fh:
        results[name] = json.loads(fh.read() or '{"imported": [], "error": "no report"}')
    os.waitpid(pid, 0)
print(json.dumps(results))
"""


@pytest.fixture(scope="module")
def import_report() -> dict:
    done = subprocess.run(
        [
            sys.executable,
            "-c",
            _DRIVER,
            json.dumps({**CHECKS, CONTROL: ("import wave", ("wave",))}),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        # BLAS threads and fork do not mix; one thread is all a learner fit here needs.
        env={**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"},
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout)


@pytest.mark.parametrize("name", ["(the parent: import ringrail)", *CHECKS])
def test_light_entry_points_import_no_forbidden_module(import_report, name):
    report = import_report[name]
    assert report["error"] is None, report["error"]
    assert report["imported"] == []


def test_the_driver_sees_a_forbidden_import(import_report):
    assert import_report[CONTROL] == {"imported": ["wave"], "error": None}
