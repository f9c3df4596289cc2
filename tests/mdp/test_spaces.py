"""Observation and action spaces: the same size for every hand, zeros in the padding, the descriptor
kept out of normalisation, and actions that decode and encode back."""

from __future__ import annotations

import pytest
import torch

from tests.mdp.conftest import parked_task
from tests.retarget.conftest import hand, hand_sources
from unibyd.hands.load import load_hand
from unibyd.mdp.actions import D_MAX, WRIST, ActionConfig, ActionSpace, exploration_std
from unibyd.mdp.env import TaskVecEnv
from unibyd.mdp.normalise import ObsNormaliser
from unibyd.mdp.observations import MORPH_SCALE, ObsBuilder, ObsConfig, ObsLayout

LAYOUT = ObsLayout.of(ObsConfig())


@pytest.mark.parametrize("source", hand_sources(), ids=lambda s: s.rsplit("/", 1)[-1])
def test_every_hand_fills_the_same_layout_with_zero_padding(source: str) -> None:
    h = hand(source)
    task = parked_task({"right": h})
    env = TaskVecEnv([task], 2, nthread=1)
    obs = env.reset()
    assert (env.obs_size, env.action_size) == (LAYOUT.size, 2 * (WRIST + D_MAX))
    p = LAYOUT.parts
    d = h.morphology.dof
    joint = obs[:, p["right/joint"]].reshape(2, 4, D_MAX)
    assert torch.all(joint[:, :, d:] == 0)
    assert torch.allclose(joint[:, 1, :d], torch.cos(joint[:, 0, :d])) and torch.allclose(
        joint[:, 2, :d], torch.sin(joint[:, 0, :d])
    )
    morph = torch.as_tensor(h.morphology.descriptor, dtype=torch.float32) / torch.tensor(MORPH_SCALE)
    assert torch.allclose(obs[:, p["right/morph"]], morph.expand(2, 3))
    assert torch.all(obs[:, p["left/present"].start : p["left/future"].stop] == 0)  # no left hand
    assert obs[:, p["right/tip_mask"]].sum(1).tolist() == [h.morphology.n_fingers] * 2
    mask = env.action_mask[0]
    assert int(mask.sum()) == WRIST + len(h.finger_actuators) and not mask[WRIST + D_MAX :].any()


def test_two_hands_fill_both_slots() -> None:
    task = parked_task({"right": load_hand("three_finger"), "left": load_hand("three_finger_left")})
    env = TaskVecEnv([task], 1, nthread=1)
    obs = env.reset()
    p = LAYOUT.parts
    assert obs[0, p["right/present"]] == 1 and obs[0, p["left/present"]] == 1
    assert int(env.action_mask[0].sum()) == 2 * (WRIST + 10)


def test_actions_decode_to_targets_and_encode_back() -> None:
    task = parked_task({"right": load_hand("three_finger")})
    space = ActionSpace(task.scene, ActionConfig(), dt=1 / 60)
    a = torch.rand(4, space.size) * 2 - 1
    a[:, ~space.mask] = 0
    wq = {"right": torch.randn(4, 6) * 0.1}
    ctrl = space.decode(a, wq)
    # a full wrist action moves the target by wrist_speed / 60 Hz = 3.3 cm
    assert torch.allclose(ctrl[:, space.wrist_ids["right"][0]], wq["right"][:, 0] + a[:, 0] * 2.0 / 60)
    back = space.encode({"right": ctrl[:, space.wrist_ids["right"]]}, {"right": ctrl[:, space.finger_ids["right"]]}, wq)
    assert torch.allclose(back, a, atol=1e-5)
    lo, hi = task.scene.model.actuator_ctrlrange[space.finger_ids["right"].numpy()].T
    ones = torch.ones(1, space.size)
    fingers = space.decode(ones, {"right": torch.zeros(1, 6)})[0, space.finger_ids["right"]]
    assert torch.allclose(fingers, torch.as_tensor(hi, dtype=torch.float32))  # +1 is the top of the range
    assert torch.allclose(space.decode(-ones, {"right": torch.zeros(1, 6)})[0, space.finger_ids["right"]],
                          torch.as_tensor(lo, dtype=torch.float32))  # fmt: skip


def test_mixed_hands_in_one_batch_keep_their_descriptors_through_normalisation() -> None:
    tasks = [parked_task({"right": load_hand(n)}) for n in ("parallel_gripper", "five_finger_dexterous")]
    env = TaskVecEnv(tasks, [3, 2], nthread=1)
    obs = env.reset()
    norm = ObsNormaliser(env.layout.norm_mask)
    norm.update(obs)
    out = norm(obs)
    m = env.layout.parts["right/morph"]
    assert torch.equal(out[:, m], obs[:, m])
    assert out[:3, m].tolist() != out[3:, m].tolist()
    assert env.task_index.tolist() == [0, 0, 0, 1, 1]
    moving = env.layout.norm_mask & (obs.std(0) > 1e-3)
    assert torch.allclose(out[:, moving].mean(0), torch.zeros(int(moving.sum())), atol=1e-4)


def test_normaliser_merges_batches_exactly() -> None:
    x = torch.randn(100, 4, dtype=torch.float64) * 3 + 1
    norm = ObsNormaliser(torch.tensor([True, True, True, False]))
    norm.update(x[:30])
    norm.update(x[30:])
    assert torch.allclose(norm.mean, x.mean(0)) and torch.allclose(norm.var, x.var(0, unbiased=False))


def test_a_hand_beyond_d_max_is_refused() -> None:
    from unibyd.mdp.actions import SpaceError

    task = parked_task({"right": load_hand("five_finger_dexterous")})
    with pytest.raises(SpaceError, match="more than D_max = 8"):
        ActionSpace(task.scene, ActionConfig(d_max=8), dt=1 / 60)
    with pytest.raises(SpaceError, match="D_h = 20 > D_max = 8"):
        ObsBuilder(task.scene, task.targets, ObsConfig(d_max=8))


def test_exploration_noise_is_set_in_physical_units() -> None:
    """sigma = noise / full-action speed: 0.1 m/s of 2 m/s, 0.9 rad/s of 30 rad/s, 0.1 of the fingers."""
    std = exploration_std(ActionConfig())
    width = WRIST + D_MAX
    assert std.shape == (2 * width,)
    for s in (0, width):
        assert torch.allclose(std[s : s + 3], torch.tensor(0.05))
        assert torch.allclose(std[s + 3 : s + 6], torch.tensor(0.03))
        assert torch.allclose(std[s + 6 : s + width], torch.tensor(0.1))
    slow = exploration_std(ActionConfig(wrist_speed=1.0))  # the same m/s is a larger share of a slower range
    assert torch.allclose(slow[:3], torch.tensor(0.1))


def test_without_vmorph_the_descriptor_reads_zero(lift_gripper) -> None:
    """The appendix's ablation: `ObsConfig(morph=False)` zeros `v_morph`, nothing else."""
    from unibyd.mdp.env import EnvConfig

    frames = torch.tensor([0, 30])
    on = TaskVecEnv([lift_gripper], 2, nthread=1).reset_at(frames)
    env = TaskVecEnv([lift_gripper], 2, EnvConfig(obs=ObsConfig(morph=False)), nthread=1)
    off = env.reset_at(frames)
    morph = env.layout.parts["right/morph"]
    assert float(on[:, morph].abs().min()) > 0 and float(off[:, morph].abs().max()) == 0.0
    rest = torch.ones(env.obs_size, dtype=torch.bool)
    rest[morph] = False
    assert torch.equal(on[:, rest], off[:, rest])
