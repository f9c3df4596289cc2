"""`unibyd` command line: `unibyd demo`, `unibyd hands [list|show HAND]`, `unibyd human [inspect|synth|show|convert]`,
`unibyd retarget --demo FILE --hand HAND`, `unibyd retarget show --demo FILE --hand HAND --out FILE.gif`,
`unibyd replay --demo FILE --hand HAND [--support] [--json] [--video FILE]`,
`unibyd train --demo FILE --hand HAND [--method unibyd|base] [--run DIR] [--resume]`,
`unibyd eval --run DIR`, `unibyd export --run DIR --out policy.onnx`, `unibyd deploy --run DIR`,
`unibyd score --run DIR`, `unibyd rate serve|export --db FILE`, `unibyd bench ...`.

Every command is a config dataclass; tyro turns its fields (and their docstrings) into options.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path
from typing import Annotated, Any, Literal

import tyro

from unibyd.bench.cli import Bench
from unibyd.deploy.cli import Deploy, Export
from unibyd.errors import UniBYDError
from unibyd.human.cli import Human
from unibyd.retarget.cli import Retarget
from unibyd.rl.cli import Eval, Train
from unibyd.score.cli import Rate, Score
from unibyd.sim.cli import Replay


@dataclasses.dataclass
class HandsList:
    """List the built-in hands with their descriptors [N_finger, D_h, N_body]."""

    def run(self) -> None:
        from unibyd.hands import builtin
        from unibyd.hands.load import load_hand

        print(f"{'hand':38s} {'fingers':>7s} {'D_h':>4s} {'N_body':>6s}  descriptor")
        for name in builtin.names():
            if name in builtin.BUILDERS:
                continue
            morph = load_hand(name).morphology
            desc = [int(x) for x in morph.descriptor]
            print(f"{name:38s} {morph.n_fingers:7d} {morph.dof:4d} {morph.n_bodies:6d}  {desc}")
        print(
            "\nAlso: any .urdf / .xml (MJCF) path, or menagerie:NAME[/ENTRY] (e.g. menagerie:shadow_hand/right_hand)."
        )


@dataclasses.dataclass
class HandsShow:
    """Print the morphology of one hand (built-in name, URDF/MJCF path, or menagerie:NAME[/ENTRY])."""

    hand: tyro.conf.Positional[str]
    """The hand to show."""
    json: bool = False
    """Print JSON instead of a table."""
    png: Path | None = None
    """Also render the four standard views with the fingertips marked into this PNG file."""
    side: Literal["left", "right"] | None = None
    """Which side the source model is (inferred from its names when omitted)."""
    mirror: bool = False
    """Mirror the hand into the other side."""

    def run(self) -> None:
        from unibyd.hands.load import load_hand

        hand = load_hand(self.hand, side=self.side, mirror=self.mirror)
        info = hand.describe()
        if self.png is not None:
            from unibyd.viz.render import save_hand_picture

            info["png"] = str(save_hand_picture(hand, self.png))
        if self.json:
            print(json.dumps(info, indent=2))
            return
        print(f"{info['name']} ({info['side']} hand) from {info['source']}")
        print(f"  descriptor [N_finger, D_h, N_body] = {info['descriptor']}   mass {info['mass_kg']} kg")
        print(f"  palm: {info['palm']}   locked wrist joints: {info['locked_wrist_joints'] or 'none'}")
        print(f"  actuated joints ({info['dof']}): {', '.join(info['actuated_joints'])}")
        for mj in info["mimic_joints"]:
            print(f"  mimic: {mj['follower']} = {mj['polycoef'][0]:+.4g} {mj['polycoef'][1]:+.4g} * {mj['leader']}")
        print("  fingertips (home pose, world frame [m]):")
        for tip in info["fingertips"]:
            pos = ", ".join(f"{x:+.4f}" for x in tip["position"])
            print(f"    {tip['role']:7s} on {tip['link']:24s} ({pos})  role from {tip['role_from']}")
        if "png" in info:
            print(f"  picture: {info['png']}")


@dataclasses.dataclass
class Hands:
    """Robot hands: list the built-in ones, or show one."""

    cmd: Annotated[HandsList, tyro.conf.subcommand("list")] | Annotated[HandsShow, tyro.conf.subcommand("show")] = (
        dataclasses.field(default_factory=HandsList)
    )

    def run(self) -> None:
        self.cmd.run()


@dataclasses.dataclass
class Demo:
    """The main job on built-in defaults: every built-in hand, synthetic demonstrations, retargeting,
    physics replays, task episodes, then a policy trained and evaluated (runs/demo/report.md)."""

    out: Path = Path("out/demo")
    """Where pictures and the summary go."""
    run_dir: Annotated[Path, tyro.conf.arg(name="run")] = Path("runs/demo")
    """The training run's folder (started over each time)."""
    train: bool = True
    """Train and evaluate a policy at the end (`--no-train`: skip)."""

    def run(self) -> None:
        from unibyd.demo import run_demo

        run_demo(self.out, self.run_dir, self.train)


def main(argv: list[str] | None = None) -> None:
    """Entry point of the `unibyd` command."""
    args = list(sys.argv[1:] if argv is None else argv)
    if args[:2] == ["retarget", "show"]:  # `retarget` takes options itself, so `show` is dispatched here
        from unibyd.retarget.cli import RetargetShow

        _run(tyro.cli(RetargetShow, args=args[2:], prog="unibyd retarget show"))
        return
    if args[:2] == ["bench", "methods"]:
        from unibyd.bench.cli import BenchMethods

        _run(tyro.cli(BenchMethods, args=args[2:], prog="unibyd bench methods"))
        return
    if args[:2] == ["bench", "report"]:
        from unibyd.bench.cli import BenchReport

        _run(tyro.cli(BenchReport, args=args[2:], prog="unibyd bench report"))
        return
    cmd = tyro.extras.subcommand_cli_from_dict(
        {
            "demo": Demo,
            "hands": Hands,
            "human": Human,
            "retarget": Retarget,
            "replay": Replay,
            "train": Train,
            "eval": Eval,
            "bench": Bench,
            "export": Export,
            "deploy": Deploy,
            "score": Score,
            "rate": Rate,
        },
        args=args,
        prog="unibyd",
        config=(tyro.conf.OmitSubcommandPrefixes,),
    )
    _run(cmd)


def _run(cmd: Any) -> None:
    try:
        cmd.run()
    except UniBYDError as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
