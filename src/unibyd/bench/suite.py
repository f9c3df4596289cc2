"""The benchmark suite: tasks (a demonstration x a hand), grouped as in the paper's Table 1, and tiers.

Groups: 2-finger one hand, 3-finger one hand, 5-finger one hand, 5-finger two hands (and Allegro as
an extra 4-finger row). One-hand tasks come from GRAB sequences (one per category: lift, pass,
inspect, drink, pour, use, offhand, eat; the demo is cropped to its manipulation window, so a `pass`
ends before the hand-off), two-hand tasks from the synthetic generator (six categories). A GRAB task
names its sequence; the data folder is given at run time (`--data`), nothing needs `../shared`.

Tiers:
- `smoke`: the synthetic lift on the built-in gripper with `make demo`'s epochs and T_decay (~6 minutes for
  its three methods; the test suite runs the same path with a budget of seconds);
- `dev`: one GRAB lift per one-hand group, plus a two-hand synthetic task, for retarget / base /
  unibyd and 3 seeds, sized from the trainer's measured time to SR on one core: 500 epochs or 30
  minutes, but 60 minutes for the two-hand lift (its first periodic SR >= 0.8 at epochs 125-175, but
  its 500 epochs took 28-45 min with two entries side by side, and the epochs, not the clock, should
  end an entry: then a seed trains the same on any machine), the Panda
  `cubesmall_lift` 750 epochs or 60 minutes (its seeds' first periodic SR >= 0.8 came at epochs
  250-500 of a 500-epoch budget, and at 550-675 for four of seven seeds extended to 750: docs/results.md),
  the Inspire 1200 epochs or 50 minutes (its first 1.0 at epoch 1000, 42.6 min). Its 24 trained
  entries take about 8-9 hours on two workers here (docs/results.md);
- `full`: every task x hand of the groups, for a cluster or a GPU, and the `mixed hands` tasks (one
  policy across several hands: `unibyd bench --tier full --groups "mixed hands" --methods unibyd
  no_vmorph` is the `v_morph` ablation).
"""

from __future__ import annotations

import dataclasses
from typing import Literal

Group = Literal["2-finger", "3-finger", "5-finger", "4-finger", "5-finger two hands", "mixed hands"]
Tier = Literal["smoke", "dev", "full"]
GROUP_ORDER: tuple[Group, ...] = ("2-finger", "3-finger", "5-finger", "5-finger two hands", "4-finger", "mixed hands")
"""The paper's Table 1 column order, then the extra rows."""


@dataclasses.dataclass(frozen=True)
class TaskSpec:
    """One benchmark task: `demo` is `synth:<name>` (generated, seed 0) or `grab:<sequence>` (a file
    `<sequence>.npz` of the data folder); `hand` a hand source (`load_hand`: built-in name or a path
    relative to the hands folder)."""

    category: str
    demo: str
    hand: str
    group: Group
    max_minutes: float | None = None
    """This task's training budget [min] in its tier (None: the tier's; `--max-minutes` overrides)."""
    max_epochs: int | None = None
    """This task's epochs in its tier (None: the tier's; `--max-epochs` overrides)."""

    @property
    def hands(self) -> list[str]:
        """The hand sources: several joined by `+` train one policy across them (the `v_morph` ablation)."""
        return self.hand.split("+")

    @property
    def name(self) -> str:
        short = [h.rsplit("/", 1)[-1].removesuffix(".urdf").removesuffix(".xml") for h in self.hands]
        return f"{self.demo.split(':', 1)[1]}/{'+'.join(short)}"

    @property
    def synthetic(self) -> bool:
        return self.demo.startswith("synth:")


GRAB_CATEGORIES: dict[str, str] = {
    "lift": "cubesmall_lift",
    "pass": "apple_pass_1",
    "inspect": "cylindersmall_inspect_1",
    "drink": "cup_drink_1",
    "pour": "cup_pour_1",
    "use": "flashlight_on_1",
    "offhand": "banana_offhand_1",
    "eat": "apple_eat_1",
}
"""One GRAB sequence per one-hand category."""

TWO_HAND_CATEGORIES = ("lift_large", "carry_large", "tilt_large", "handover_r2l", "handover_l2r", "regrasp_rotate")
"""The synthetic two-hand tasks (`unibyd.human.synth.TASKS`)."""

GROUP_HANDS: dict[Group, tuple[str, ...]] = {
    "2-finger": ("panda_gripper/panda_gripper_glb.urdf", "parallel_gripper"),
    "3-finger": ("barrett_hand/bhand_model.urdf", "three_finger"),
    "5-finger": ("inspire_hand/inspire_hand_right.urdf", "shadow_hand/shadow_hand_right.urdf"),
    "4-finger": ("allegro_hand/allegro_hand_right.urdf",),
    "5-finger two hands": ("five_finger_dexterous",),
}
"""The hands of each group: the shared robot hands (paths under the hands folder) and built-ins."""


def full_suite() -> list[TaskSpec]:
    """Every category on every hand of its group."""
    out = [
        TaskSpec(cat, f"grab:{seq}", hand, group)
        for group in ("2-finger", "3-finger", "5-finger", "4-finger")
        for hand in GROUP_HANDS[group]
        for cat, seq in GRAB_CATEGORIES.items()
    ]
    out += [
        TaskSpec(cat.split("_")[0], f"synth:{cat}", hand, "5-finger two hands")
        for hand in GROUP_HANDS["5-finger two hands"]
        for cat in TWO_HAND_CATEGORIES
    ]
    return out + list(MIXED)


_LEARNT = "+".join(GROUP_HANDS[g][0] for g in ("2-finger", "5-finger"))
MIXED: tuple[TaskSpec, ...] = (
    TaskSpec("lift", "synth:lift", "parallel_gripper+three_finger", "mixed hands"),
    TaskSpec("lift", "grab:cubesmall_lift", "+".join(GROUP_HANDS[g][0] for g in ("2-finger", "3-finger", "5-finger")),
             "mixed hands"),
    TaskSpec("lift", "grab:cubesmall_lift", _LEARNT, "mixed hands", max_minutes=120.0, max_epochs=1200),
)  # fmt: skip
"""One policy across several hands: where `v_morph` varies (the `no_vmorph` ablation's tasks). The last
pairs the Panda and the Inspire, the two hands whose GRAB lift UniBYD learns alone in the `dev` tier
(first periodic SR >= 0.8 by epoch 250-675 and 575-775: docs/results.md), with the Inspire's 1200
epochs: only a pair that both learn shows what `v_morph` adds (seeds 0-1, 1200 epochs in about 100
min with two entries side by side here: 100 % on both hands with it on both seeds, 92 and 100 %
without; periodic SR first >= 0.8 at epochs 750 / 700 with it, 1000 / 900 without). The built-in
three-finger hand does not learn the synthetic lift (0 %, with or without `v_morph`), and of the
hands tried only the parallel gripper's expert holds that lift (docs/results.md)."""


SMOKE: tuple[TaskSpec, ...] = (TaskSpec("lift", "synth:lift", "parallel_gripper", "2-finger"),)
DEV_METHODS = ("retarget", "base", "unibyd")
SMOKE_METHODS = ("retarget", "base", "unibyd")


def tier_tasks(tier: Tier) -> list[TaskSpec]:
    """The tasks of a tier (see the module docstring)."""
    if tier == "smoke":
        return list(SMOKE)
    if tier == "dev":
        return [
            TaskSpec(
                "lift", "grab:cubesmall_lift", GROUP_HANDS["2-finger"][0], "2-finger", max_minutes=60.0, max_epochs=750
            ),  # its seeds first reach 80 % at epochs 250-675
            TaskSpec("lift", "grab:cubesmall_lift", GROUP_HANDS["3-finger"][0], "3-finger"),
            TaskSpec(
                "lift", "grab:cubesmall_lift", GROUP_HANDS["5-finger"][0], "5-finger", max_minutes=50.0, max_epochs=1200
            ),  # UniBYD's breakthrough comes later on the Inspire
            TaskSpec(
                "lift", "synth:lift_large", GROUP_HANDS["5-finger two hands"][0], "5-finger two hands", max_minutes=60.0
            ),  # 500 epochs took 28-45 min with two entries side by side
        ]
    return full_suite()


def select(tasks: list[TaskSpec], hands: tuple[str, ...] = (), groups: tuple[str, ...] = ()) -> list[TaskSpec]:
    """Tasks whose hand name contains one of `hands` and whose group is one of `groups` (empty: all)."""
    keep = [t for t in tasks if not hands or any(h in t.hand for h in hands)]
    return [t for t in keep if not groups or t.group in groups]
