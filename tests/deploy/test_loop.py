"""The runtime loop against the simulator standing in for a robot: the expert's actions give the
evaluation's episode, scripted policies produce each failure of the taxonomy, out-of-range and
non-finite actions are caught, finger targets are rate-limited, the rate is held."""

from __future__ import annotations

import time

import numpy as np
import pytest
import torch

from tests.deploy.conftest import ExpertPolicy
from unibyd.deploy.loop import DeployError, RuntimeConfig, RuntimeLoop, tally
from unibyd.deploy.robot import Reading, SimRobot
from unibyd.deploy.safety import SafetyConfig
from unibyd.mdp.env import TaskVecEnv
from unibyd.mdp.task import Task
from unibyd.rl.evaluate import EvalConfig, evaluate

NO_RATE_LIMIT = RuntimeConfig(realtime=False, safety=SafetyConfig(finger_rate=1e9))


class RecordingRobot(SimRobot):
    """A `SimRobot` that keeps every command it was sent."""

    def __init__(self, task: Task) -> None:
        super().__init__(task)
        self.log: list[np.ndarray] = []

    def send(self, targets: dict[str, np.ndarray]) -> None:
        self.log.append(np.concatenate(list(targets.values())))
        super().send(targets)


def trial(task: Task, policy, cfg: RuntimeConfig = NO_RATE_LIMIT, robot: SimRobot | None = None):
    robot = robot or SimRobot(task)
    loop = RuntimeLoop(task, policy, robot, cfg=cfg)
    if isinstance(policy, ExpertPolicy):
        policy.loop = loop
    robot.reset(task.targets.states[0])
    return loop.run(), robot, loop


def test_expert_actions_give_the_evaluations_episode(lift_gripper: Task) -> None:
    """The Retarget baseline through the loop ends where `evaluate(None)`'s trial 0 ends, the same way."""
    report, _, _ = trial(lift_gripper, ExpertPolicy())
    result = evaluate(None, lambda n: TaskVecEnv([lift_gripper], n, nthread=1), EvalConfig.nominal(1))
    assert report.ticks == int(result.lengths[0])
    assert report.success == bool(result.successes[0])


def _set(frames: range, columns: slice, value: float):
    def edit(frame: int, action: torch.Tensor) -> torch.Tensor:
        if frame in frames:
            action[:, columns] = value
        return action

    return edit


@pytest.mark.parametrize(
    ("edit", "outcome"),
    [
        (_set(range(60, 200), slice(6, 7), 1.0), "object_drop"),  # jaw opened once the expert has lifted
        (_set(range(0, 15), slice(0, 1), 1.0), "hand_object_collision"),  # wrist swept into the cube
        (_set(range(0, 15), slice(2, 3), -1.0), "table_collision"),  # wrist driven down
        (_set(range(0, 15), slice(2, 3), 1.0), "joint_limit"),  # wrist driven out of the workspace
    ],
)
def test_scripted_failures_are_classified(lift_gripper: Task, edit, outcome: str) -> None:
    report, robot, _ = trial(lift_gripper, ExpertPolicy(edit))
    assert report.outcome == outcome, report.detail
    assert robot.stopped is not None and robot.stopped.startswith(outcome)
    assert tally([report])["outcomes"][outcome] == 1


@pytest.mark.parametrize(("value", "beyond_bound"), [(1.5, True), (1.05, False)])
def test_out_of_range_actions_are_clipped_and_counted(lift_gripper: Task, value: float, beyond_bound: bool) -> None:
    robot = RecordingRobot(lift_gripper)
    report, _, loop = trial(lift_gripper, ExpertPolicy(_set(range(0, 200), slice(6, 7), value)), robot=robot)
    assert report.ticks == len(robot.log) > 0
    assert report.clipped == report.ticks  # one finger entry each tick
    assert report.out_of_bound == (report.ticks if beyond_bound else 0)
    finger = loop.actions.finger_ids["right"][0]
    sent = np.stack(robot.log)
    hi = lift_gripper.scene.model.actuator_ctrlrange[finger, 1]
    np.testing.assert_allclose(sent[:, finger], hi, rtol=1e-6)  # the clipped action: the top of the range


def test_non_finite_actions_stop_before_anything_is_sent(lift_gripper: Task) -> None:
    robot = RecordingRobot(lift_gripper)
    report, _, _ = trial(lift_gripper, lambda obs: torch.full((1, 56), float("nan")), robot=robot)
    assert report.outcome == "policy_fault" and report.ticks == 0 and robot.log == []
    assert robot.stopped is not None and robot.stopped.startswith("policy_fault")


class FaultyRobot(SimRobot):
    """Reports a NaN object position from read `after` on."""

    def __init__(self, task: Task, after: int) -> None:
        super().__init__(task)
        self.after, self.reads = after, 0

    def read(self) -> Reading:
        reading = super().read()
        self.reads += 1
        if self.reads > self.after:
            reading.obj_pos = np.full(3, np.nan)
        return reading


def test_unusable_readings_are_a_robot_fault(lift_gripper: Task) -> None:
    report, _, _ = trial(lift_gripper, ExpertPolicy(), robot=FaultyRobot(lift_gripper, after=3))
    assert report.outcome == "robot_fault" and report.ticks == 3


def test_finger_targets_are_rate_limited(lift_gripper: Task) -> None:
    flip = lambda frame, action: _set(range(0, 200), slice(6, 7), 1.0 if frame % 2 else -1.0)(frame, action)
    cfg = RuntimeConfig(realtime=False)
    robot = RecordingRobot(lift_gripper)
    report, _, loop = trial(lift_gripper, ExpertPolicy(flip), cfg, robot)
    finger = int(loop.actions.finger_ids["right"][0])
    steps = np.abs(np.diff(np.stack(robot.log)[:, finger]))
    assert report.rate_limited > 0
    assert steps.max() <= float(loop.max_step[finger]) * (1 + 1e-5)


def test_realtime_ticks_keep_the_control_period(lift_gripper: Task) -> None:
    cfg = RuntimeConfig(realtime=True)
    start = time.monotonic()
    report, _, _ = trial(lift_gripper, ExpertPolicy(), cfg, FaultyRobot(lift_gripper, after=6))
    elapsed = time.monotonic() - start
    assert report.ticks == 6
    assert elapsed >= 6 * lift_gripper.targets.dt * 0.99


def test_a_rate_the_policy_was_not_trained_at_is_refused(lift_gripper: Task) -> None:
    with pytest.raises(DeployError, match="--fps 20"):
        RuntimeLoop(lift_gripper, ExpertPolicy(), SimRobot(lift_gripper), cfg=RuntimeConfig(rate_hz=20.0))
