"""`unibyd` command line: `unibyd demo`, `unibyd hands [list|show HAND]`, `unibyd human [inspect|synth|show]`,
`unibyd retarget --demo FILE --hand HAND`, `unibyd retarget show --demo FILE --hand HAND --out FILE.gif`,
`unibyd replay --demo FILE --hand HAND [--support] [--json] [--video FILE]`,
`unibyd train --demo FILE --hand HAND [--method unibyd|base] [--run DIR] [--resume]`,
`unibyd eval --run DIR`, `unibyd export --run DIR --out policy.onnx`, `unibyd deploy --run DIR`,
`unibyd score --run DIR`, `unibyd rate serve|export --db FILE`, `unibyd bench ...`.

Every command is a config dataclass; tyro turns its fields (and their docstrings) into options.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import importlib.util
import json
import os
import sys
from pathlib import Path
from typing import Annotated, Any, Literal

import tyro

from unibyd.errors import UniBYDError

COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("unibyd.cli", "Demo"),
    "hands": ("unibyd.cli", "Hands"),
    "human": ("unibyd.human.cli", "Human"),
    "retarget": ("unibyd.retarget.cli", "Retarget"),
    "replay": ("unibyd.sim.cli", "Replay"),
    "train": ("unibyd.rl.cli", "Train"),
    "eval": ("unibyd.rl.cli", "Eval"),
    "bench": ("unibyd.bench.cli", "Bench"),
    "export": ("unibyd.deploy.cli", "Export"),
    "deploy": ("unibyd.deploy.cli", "Deploy"),
    "score": ("unibyd.score.cli", "Score"),
    "rate": ("unibyd.score.cli", "Rate"),
}
"""Each subcommand: the module and the config dataclass that run it. A module is imported only when
its command runs (or shows its help), so `unibyd --help` and the light commands do not wait for
torch or MuJoCo to load."""

SUBCOMMANDS: dict[tuple[str, str], tuple[str, str]] = {
    ("retarget", "show"): ("unibyd.retarget.cli", "RetargetShow"),
    ("bench", "methods"): ("unibyd.bench.cli", "BenchMethods"),
    ("bench", "report"): ("unibyd.bench.cli", "BenchReport"),
    ("bench", "experts"): ("unibyd.bench.cli", "BenchExperts"),
}
"""Commands whose config is not a subcommand of the first word's (`retarget` and `bench` take
options themselves), dispatched on their first two words."""


def summary(module: str, name: str) -> str:
    """The first paragraph of the docstring of class `name` in `module`'s source, read without
    importing the module [one line; "" when it has none]."""
    spec = importlib.util.find_spec(module)
    assert spec is not None and spec.origin is not None, module
    tree = ast.parse(Path(spec.origin).read_text())
    found = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == name)
    return " ".join((ast.get_docstring(found) or "").split("\n\n")[0].split())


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


def command(module: str, name: str) -> type:
    """The config dataclass `name` of `module` (imported now)."""
    return getattr(importlib.import_module(module), name)


def main(argv: list[str] | None = None) -> None:
    """Entry point of the `unibyd` command: imports only the module of the command given. Output
    piped into a reader that stops early (`| head`) ends the command quietly."""
    try:
        _main(list(sys.argv[1:] if argv is None else argv))
        sys.stdout.flush()  # here, not at exit, where a closed pipe's error cannot be caught
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        raise SystemExit(1) from None


def _main(args: list[str]) -> None:
    if args[:1] == ["--"]:  # `torchrun ... -m unibyd.cli -- train ...`
        args = args[1:]
    if tuple(args[:2]) in SUBCOMMANDS:
        _run(tyro.cli(command(*SUBCOMMANDS[args[0], args[1]]), args=args[2:], prog=f"unibyd {args[0]} {args[1]}"))
        return
    if args[:1] and args[0] in COMMANDS:
        _run(tyro.cli(command(*COMMANDS[args[0]]), args=args[1:], prog=f"unibyd {args[0]}",
                      config=(tyro.conf.OmitSubcommandPrefixes,)))  # fmt: skip
        return
    # no command, a help flag or an unknown word: tyro's list of the commands (and its error), from
    # stand-ins that carry each command's summary, so that nothing heavy is imported to print it
    stand_ins = {name: dataclasses.make_dataclass(cls, [], namespace={"__doc__": summary(module, cls)})
                 for name, (module, cls) in COMMANDS.items()}  # fmt: skip
    tyro.extras.subcommand_cli_from_dict(stand_ins, args=args, prog="unibyd",
                                         config=(tyro.conf.OmitSubcommandPrefixes,))  # fmt: skip
    raise SystemExit(2)  # not reached: every args that no command takes makes tyro exit


def _run(cmd: Any) -> None:
    try:
        cmd.run()
    except UniBYDError as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
