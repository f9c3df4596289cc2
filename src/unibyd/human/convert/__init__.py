"""Converters from raw datasets to `HumanDemo` files.

`arctic` (`human.convert.arctic`) reads ARCTIC's two-hand sequences with articulated objects in the layout
ArtiGrasp publishes (keypoints already computed: no MANO model needed).

Raw OakInk-V2 and GRAB store MANO parameters (pose, shape, translation), not keypoints: turning them
into the 21 keypoints needs the MANO hand model, whose files each user downloads under MANO's own
licence (https://mano.is.tue.mpg.de) and which UniBYD can neither ship nor fetch. A converter is a
`Converter` registered in `CONVERTERS`; it imports its heavy dependencies (a MANO layer such as
`smplx`, to be declared as the `mano` extra with the first converter) only when it runs, and checks
the user's MANO folder first (`check_mano_dir`).

No MANO converter is registered yet: no raw dataset or MANO files are available where UniBYD is built
and tested, and a converter that was never run against real data is not offered. The GRAB layout of
`human.demo` (keypoints already computed) loads without any converter.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

from unibyd.errors import DemoError

MANO_FILES = ("MANO_RIGHT.pkl", "MANO_LEFT.pkl")
"""The model files a MANO converter needs in the user's MANO folder."""


@dataclasses.dataclass(frozen=True)
class Converter:
    """A raw-dataset converter: `run(source, out_dir, mano_dir)` writes `.npz` demos and returns them."""

    name: str
    description: str
    needs_mano: bool
    run: Callable[[Path, Path, Path | None], list[Path]]


def _arctic(source: Path, out_dir: Path, mano_dir: Path | None) -> list[Path]:
    from unibyd.human.convert.arctic import convert_arctic

    return [Path(row["file"]) for row in convert_arctic(source, out_dir) if "file" in row]


CONVERTERS: dict[str, Converter] = {
    "arctic": Converter("arctic", "ARCTIC two-hand, articulated objects (ArtiGrasp's layout)", False, _arctic),
}


def check_mano_dir(mano_dir: Path | None) -> Path:
    """The user's MANO model folder, checked; `DemoError` says what is missing and where to get it."""
    if mano_dir is None:
        raise DemoError(
            "this converter needs the MANO hand model: download it from https://mano.is.tue.mpg.de "
            "(free registration, MANO licence) and pass its folder with --mano-dir"
        )
    missing = [f for f in MANO_FILES if not (Path(mano_dir) / f).is_file()]
    if missing:
        raise DemoError(f"MANO folder {mano_dir} lacks {', '.join(missing)} (from the MANO download's models/)")
    return Path(mano_dir)


def convert(dataset: str, source: Path, out_dir: Path, mano_dir: Path | None = None) -> list[Path]:
    """Run the converter registered for `dataset`."""
    if dataset not in CONVERTERS:
        known = ", ".join(CONVERTERS) or "none registered yet (see unibyd.human.convert)"
        raise DemoError(f"no converter for dataset {dataset!r}; available: {known}")
    conv = CONVERTERS[dataset]
    if conv.needs_mano:
        check_mano_dir(mano_dir)
    return conv.run(source, out_dir, mano_dir)
