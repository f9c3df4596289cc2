"""`unibyd human ...`: inspect, synthesize and look at human demonstrations."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import numpy.typing as npt
import tyro


@dataclasses.dataclass
class HumanInspect:
    """Frames, fps, duration, object, manipulation window, contacts per finger and problems of a demo
    (or, for a folder, one line per demo in it)."""

    file: tyro.conf.Positional[Path]
    """The demo (.npz: UniBYD's layout or GRAB's), or a folder of them."""
    json: bool = False
    """Print JSON (with `window` and `problems`) instead of text."""
    plot: Path | None = None
    """Also write the contact analysis over time to this PNG."""
    objects: tuple[Path, ...] = ()
    """Extra folders searched for object meshes (before the demo's folder, $UNIBYD_OBJECT_PATH, ~/.local/share)."""

    def run(self) -> None:
        from unibyd.human.demo import load_demo
        from unibyd.human.inspect import format_summary, summarize

        if self.file.is_dir():
            self._folder()
            return
        demo = load_demo(self.file)
        info, analysis = summarize(demo, self.objects)
        if self.plot is not None and analysis is not None:
            from unibyd.viz.plots import plot_contacts

            info["plot"] = str(plot_contacts(demo, analysis, self.plot))
        print(json.dumps(info, indent=2) if self.json else format_summary(info))
        if "plot" in info and not self.json:
            print(f"  plot: {info['plot']}")
        if not info["valid"]:
            raise SystemExit(1)  # a script can gate on it: 1 = the demo has errors, 2 = unreadable

    def _folder(self) -> None:
        from tqdm import tqdm

        from unibyd.errors import DemoError
        from unibyd.human.demo import load_demo
        from unibyd.human.inspect import summarize

        files = sorted(self.file.glob("*.npz"))
        if not files:
            raise DemoError(f"no .npz demos in {self.file}")
        rows = []
        for path in tqdm(files, desc="demos", unit="file"):
            try:
                info, _ = summarize(load_demo(path), self.objects)
            except DemoError as err:  # a broken file is a row, not the end of the listing
                info = {"file": str(path), "valid": False, "problems": [{"code": "unreadable", "message": str(err)}]}
            rows.append(info)
        bad = sum(not info["valid"] for info in rows)
        if self.json:
            print(json.dumps(rows, indent=2))
            if bad:
                raise SystemExit(1)
            return
        print(f"{'file':36s} {'frames':>6s} {'window [s]':>13s} {'valid':>5s}  problems")
        for info in rows:
            window = "{:.1f}-{:.1f}".format(*info["window_s"]) if info.get("window_s") else "none"
            codes = ", ".join(sorted({p["code"] for p in info["problems"]})) or "-"
            name = Path(info["file"]).name
            print(
                f"{name:36s} {info.get('frames', 0):6d} {window:>13s} {'yes' if info['valid'] else 'NO':>5s}  {codes}"
            )
        print(f"\n{len(rows)} demos, {len(rows) - bad} valid, {bad} with errors (details: unibyd human inspect FILE)")
        if bad:
            raise SystemExit(1)


@dataclasses.dataclass
class HumanSynth:
    """Make a synthetic demonstration (one or two hands); `--list` shows the tasks."""

    task: tyro.conf.Positional[str | None] = None
    """The task (see --list)."""
    out: Path | None = None
    """The .npz file to write (default out/human/<task>_s<seed>.npz)."""
    seed: int = 0
    """Random seed: the same seed gives the same demo."""
    object: str | None = None
    """Object: a built-in one (box, ball, can, bottle, large_box) or a mesh name on the search path."""
    side: Literal["right", "left"] = "right"
    """The hand of a one-hand task."""
    fps: float = 120.0
    """Frame rate [Hz]."""
    objects: tuple[Path, ...] = ()
    """Extra folders searched for object meshes."""
    list: bool = False
    """List the tasks and exit."""

    def run(self) -> None:
        from unibyd.human.synth import OBJECTS, TASKS, synthesize

        if self.list or self.task is None:
            print(f"{'task':16s} hands  object     description")
            for t in TASKS.values():
                print(f"{t.name:16s} {t.hands:5d}  {t.default_object:10s} {t.description}")
            print(f"\nbuilt-in objects: {', '.join(OBJECTS)} (or any mesh name found on the search path)")
            return
        demo = synthesize(self.task, self.seed, self.object, self.side, self.fps, tuple(str(p) for p in self.objects))
        out = self.out or Path("out/human") / f"{self.task}_s{self.seed}.npz"
        demo.save(out)
        print(f"{out}: {demo.num_frames} frames ({demo.duration:.1f} s), hands {', '.join(demo.sides)}")


@dataclasses.dataclass
class HumanShow:
    """Render a demo (hand skeletons and the object over time) to a GIF, MP4 or PNG strip."""

    file: tyro.conf.Positional[Path]
    """The demo (.npz)."""
    out: Path
    """Output: .gif or .mp4 (a video), or .png (six moments)."""
    fps: float = 20.0
    """Frame rate of the video [Hz]."""
    width: int = 480
    """Frame width [px]."""
    height: int = 360
    """Frame height [px]."""
    window: bool = False
    """Show only the manipulation window."""
    objects: tuple[Path, ...] = ()
    """Extra folders searched for object meshes."""

    def run(self) -> None:
        from unibyd.human.demo import Side, load_demo
        from unibyd.human.segment import analyse_contacts
        from unibyd.viz.demo_video import save_demo_media

        demo = load_demo(self.file)
        shape = demo.shape(self.objects)
        analysis = analyse_contacts(demo, shape)
        contacts: Mapping[Side, npt.NDArray[np.bool_]] = analysis.contact
        if self.window and analysis.window is not None:
            a, b = analysis.window
            demo = demo.frames(slice(a, b))
            contacts = {side: c[a:b] for side, c in analysis.contact.items()}
        path = save_demo_media(demo, shape, self.out, self.fps, (self.width, self.height), contacts)
        print(f"{path}: {demo.num_frames} frames of {self.file.name}")


@dataclasses.dataclass
class HumanConvert:
    """Convert a dataset you hold into UniBYD demo files: `arctic` (ARCTIC's two-hand sequences with
    articulated objects, in the layout ArtiGrasp publishes; no MANO model needed)."""

    dataset: tyro.conf.Positional[Literal["arctic"]]
    """The dataset's layout."""
    source: tyro.conf.Positional[Path]
    """Its folder (for `arctic`: the one holding mano_double/ and arctic/)."""
    out: Path = Path("out/human/arctic")
    """Folder for the demos (<subject>_<sequence>.npz), the objects' meshes and arctic_report.json."""
    only: tuple[str, ...] = ()
    """Only the sequences whose <subject>/<sequence> contains one of these (e.g. s1/box_use laptop)."""
    fps: float | None = None
    """The frame rate [Hz]; default the dataset's (ARCTIC: 30, see `human.convert.arctic.ARCTIC_FPS`)."""
    decompose: bool | None = None
    """Give each object part convex collision pieces by CoACD (cached; seconds to a minute a part, once).
    Default: when the `coacd` extra is installed; without pieces MuJoCo collides each part's convex hull."""

    def run(self) -> None:
        from unibyd.human.convert.arctic import ARCTIC_FPS, convert_arctic

        rows = convert_arctic(self.source, self.out, self.only, self.fps or ARCTIC_FPS, decompose=self.decompose)
        print(f"{'sequence':34s} {'frames':>11s} {'cut':>7s} {'angle [rad]':>11s}  file or reason")
        for r in rows:
            if "skipped" in r:
                print(f"{r['sequence']:34s} {'':>11s} {'':>7s} {'':>11s}  skipped: {r['skipped']}")
                continue
            cut = r["placeholders_cut"]
            frames = f"{r['frames']}/{r['frames_raw']}"
            angle = "{:.2f}-{:.2f}".format(*r["angle_range_rad"])
            print(f"{r['sequence']:34s} {frames:>11s} {cut['start']:>3d}+{cut['end']:<3d} {angle:>11s}  {r['file']}")
        done = sum("file" in r for r in rows)
        print(f"\n{done} converted, {len(rows) - done} skipped; report: {self.out / 'arctic_report.json'}")
        print(f"check them: unibyd human inspect {self.out}")


@dataclasses.dataclass
class Human:
    """Human demonstrations: inspect a file (exit status 1 when it has errors), make synthetic ones,
    render one, convert a dataset (ARCTIC)."""

    cmd: (
        Annotated[HumanInspect, tyro.conf.subcommand("inspect")]
        | Annotated[HumanSynth, tyro.conf.subcommand("synth")]
        | Annotated[HumanShow, tyro.conf.subcommand("show")]
        | Annotated[HumanConvert, tyro.conf.subcommand("convert")]
    )

    def run(self) -> None:
        self.cmd.run()
