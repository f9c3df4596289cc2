"""Fixtures for the deployment tests: the synthetic gripper lift task, an expert-following policy
for the runtime loop, and a tiny trained run."""

from __future__ import annotations

import pytest
import torch

from tests.mdp.conftest import handover_gripper, lift_gripper  # noqa: F401  (fixtures)
from tests.rl.conftest import TINY_ARGS, lift_file  # noqa: F401  (fixture)
from unibyd.deploy.loop import RuntimeLoop


class ExpertPolicy:
    """The expert's action `Δa^E` at the loop's current frame and measured wrist (the Retarget
    baseline as a loop policy), optionally edited by `edit(frame, action) -> action`."""

    def __init__(self, edit=None) -> None:
        self.loop: RuntimeLoop | None = None
        self.edit = edit

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        loop = self.loop
        assert loop is not None
        e = loop.task.targets
        nxt = min(loop.frame + 1, e.num_frames - 1)
        action = loop.actions.encode(
            {s: h.wrist_qpos[nxt][None] for s, h in e.hands.items()},
            {s: h.finger_ctrl[nxt][None] for s, h in e.hands.items()},
            {s: h.wrist_qpos for s, h in loop.twin.tensors.hands.items()},
        )
        return self.edit(loop.frame, action) if self.edit is not None else action


@pytest.fixture(scope="session")
def tiny_run(lift_file, tmp_path_factory):  # noqa: F811  (the imported fixture)
    """A gripper-lift run trained for 2 epochs (the observation statistics are not the identity)."""
    from unibyd.cli import main

    run = tmp_path_factory.mktemp("deploy") / "run"
    main(["train", "--demo", str(lift_file), "--hand", "parallel_gripper", "--fps", "30", "--run", str(run),
          "--quiet", *TINY_ARGS, "--train.max-epochs", "2", "--train.eval-every", "0"])  # fmt: skip
    return run
