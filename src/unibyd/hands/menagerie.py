"""Hands from MuJoCo Menagerie through the `mujoco-menagerie` package.

`menagerie:NAME` or `menagerie:NAME/ENTRY` (e.g. `menagerie:shadow_hand/right_hand`). The package
downloads a model on first use; `MENAGERIE_ROOT` points it at a local checkout instead.
"""

from __future__ import annotations

from pathlib import Path

from unibyd.errors import HandError

PREFIX = "menagerie:"


def menagerie_path(source: str) -> Path:
    """The MJCF file of a `menagerie:NAME[/ENTRY]` source (downloaded on first use)."""
    try:
        import mujoco_menagerie as mm
    except ImportError:  # pragma: no cover - it is a core dependency
        raise HandError("menagerie hands need the 'mujoco-menagerie' package: pip install mujoco-menagerie") from None
    name, _, entry = source.removeprefix(PREFIX).partition("/")
    try:
        robot = mm.get(name)
        entry = entry or robot.default_model
        return Path(robot.xml(entry))
    except mm.DownloadError as e:  # offline, or the archive host unreachable
        raise HandError(
            f"menagerie hand {source!r}: the model could not be downloaded ({e}). Without network, point "
            "MENAGERIE_ROOT at a local checkout of MuJoCo Menagerie (git clone "
            "https://github.com/google-deepmind/mujoco_menagerie; export MENAGERIE_ROOT=$PWD/mujoco_menagerie), "
            "or pass the model's XML file as the hand"
        ) from None
    except mm.MenagerieError as e:
        raise HandError(f"menagerie hand {source!r}: {e}") from None
