"""MuJoCo's capsule contacts agree with the analytic ring-wire clearance, substep by substep."""

import mujoco
import numpy as np

from ringrail.envs.ring_rail_v0 import RingRailEnv
from ringrail.geometry.pieces import DEFAULT_SAG


def test_contact_iff_clearance_nonpositive_within_capsule_tolerance():
    env = RingRailEnv(action_mode="pose")
    rail = env.rail
    rng = np.random.default_rng(0)
    m, d = env.model, env.data
    site = m.site("ring_center").id
    records = []
    for s0 in (0.03, 0.085, 0.149, 0.2, 0.3):  # straight-ish, tight bend, narrow passage, ...
        env.reset(seed=0, options={"init_noise": 0.0})
        env.execute(rail.threaded_pose(np.linspace(rail.s_start, s0, 60)))
        for _ in range(6):
            # Drift the ring off-centre, across and tilted, then step the physics by hand
            # (the servos get the IK target at once: no speed limit, a hard push).
            pose = rail.threaded_pose(s0)
            frame = rail.frames(s0)
            pose[:3] += frame[:, :2] @ rng.uniform(-0.005, 0.005, 2)
            env.arm.track(pose)
            d.act[:6] = env.arm.q_target  # the six servos' position references
            d.ctrl[:6] = d.ctrl[8:14] = 0.0  # held still: no reference velocity
            for _ in range(40):
                mujoco.mj_step(m, d)
                c = d.site_xpos[site].copy()
                q = np.zeros(4)
                mujoco.mju_mat2Quat(q, d.site_xmat[site])
                records.append((d.ncon > 0, rail.clearance(np.concatenate([c, q]))))
            env.execute(rail.threaded_pose(np.full(15, s0)))  # back to the centre
    contact = np.array([r[0] for r in records])
    clear = np.array([r[1] for r in records])
    assert contact.sum() > 20 and (~contact).sum() > 20  # both cases were exercised
    # The collision geometry can stick out of the analytic torus and tube by the ring
    # polygon's vertices (circumscribed: R (1 / cos(pi / 24) - 1) = 0.043 mm, on the
    # ring's outer side) plus the wire chain's chord sag (DEFAULT_SAG, 0.05 mm) plus the
    # clearance's sampling error (2.5 um): a contact never has more clearance than that.
    R = rail.ring_core_radius
    assert clear[contact].max() < R * (1 / np.cos(np.pi / 24) - 1) + DEFAULT_SAG + 2.5e-6
    assert clear[~contact].min() > -5e-5
