"""Fingertip-link proximity against MuJoCo's own geom distance, and the contact count that uses it."""

from __future__ import annotations

import mujoco
import numpy as np
import torch

from tests.mdp.test_rewards import _hand
from unibyd.mdp.proximity import TipProximity
from unibyd.mdp.task import Task
from unibyd.sim.backend import make_backend
from unibyd.sim.state import FULLPHYSICS


def _mujoco_tip_distance(task: Task, states: np.ndarray) -> np.ndarray:
    """(S, F) [m]: min over each fingertip link's collision geoms and the object's of `mj_geomDistance`."""
    sc, m = task.scene, task.scene.model
    data = mujoco.MjData(m)
    hand = sc.hands["right"]
    bodies = [f"right/{hand.model.body(int(b)).name}" for b in hand.model.site_bodyid[hand.fingertip_sites]]
    geoms = [
        [g for g in range(m.ngeom) if m.geom_bodyid[g] == m.body(b).id and (m.geom_contype[g] or m.geom_conaffinity[g])]
        for b in bodies
    ]
    out = np.zeros((len(states), len(bodies)))
    for i, st in enumerate(states):
        mujoco.mj_setState(m, data, st, FULLPHYSICS)
        mujoco.mj_kinematics(m, data)
        for f, gs in enumerate(geoms):
            out[i, f] = min(mujoco.mj_geomDistance(m, data, a, o, 0.1, None) for a in gs for o in sc.object_geoms)
    return out


def test_tip_link_distance_matches_mujoco(pour_three: Task) -> None:
    """Along the three-finger pour (approach, grasp, pour), each fingertip link's distance to the
    cylinder equals MuJoCo's exact geom distance to within the points' spacing (it can only
    over-estimate: the points lie on the link's surface) and the grid's interpolation."""
    task = pour_three
    assert task.shape is not None
    frames = torch.arange(0, task.targets.num_frames, 3)
    backend = make_backend(task.scene, len(frames), "cpu", nthread=1)
    backend.reset(torch.arange(len(frames)), task.targets.states[frames])
    ours = TipProximity(task.scene, task.shape).distance(backend.tensors, "right").numpy()
    truth = _mujoco_tip_distance(task, backend.get_state().numpy().astype(np.float64))
    close = truth < 0.03
    assert close.sum() > 0.5 * truth.size and (truth[close] < 0.005).any()  # the grasp frames are in
    err = ours[close] - truth[close]
    assert err.min() > -0.001 and err.max() < 0.002


def test_a_near_finger_counts_as_a_contact_region() -> None:
    h = _hand(n=3, f=2)
    h.finger_contacts[0] = torch.tensor([1.0, 0.0])  # one finger touching
    h.object_contacts[:] = torch.tensor([1.0, 0.0, 0.0])
    near = torch.tensor([[False, True], [True, True], [False, False]])
    assert h.contact_regions().tolist() == [1, 0, 0]
    assert h.contact_regions(near).tolist() == [2, 2, 0]


def test_expert_tip_link_distance_matches_mujoco(pour_three: Task) -> None:
    """The expert's own fingertip-link distances (`HandTargets.tiplink_distance`, the expert's
    kinematic poses) equal MuJoCo's exact geom distance in the expert's states, as the simulated ones do."""
    task = pour_three
    frames = torch.arange(0, task.targets.num_frames, 3)
    ours = task.targets.hands["right"].tiplink_distance[frames].numpy()
    truth = _mujoco_tip_distance(task, task.targets.states[frames].numpy())
    close = truth < 0.03
    assert close.sum() > 0.5 * truth.size and (truth[close] < 0.005).any()
    err = ours[close] - truth[close]
    assert err.min() > -0.001 and err.max() < 0.002
