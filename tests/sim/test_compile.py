"""`compile_spec`: MuJoCo's texture-coordinate warning of an OBJ mesh (every Shadow hand load printed
two) is silenced, and the model is the one `MjSpec.compile` gives."""

from __future__ import annotations

import warnings
from pathlib import Path

import mujoco
import numpy as np

from unibyd.sim.compile import compile_spec

# a tetrahedron whose faces name texture coordinate 2, which the file does not have
OBJ = (
    "v 0 0 0\nv 0.01 0 0\nv 0 0.01 0\nv 0 0 0.01\nvt 0 0\nf 1/1 3/2 2/1\nf 1/1 2/1 4/1\nf 1/1 4/1 3/1\nf 2/1 3/1 4/1\n"
)


def _spec(mesh: Path) -> mujoco.MjSpec:
    return mujoco.MjSpec.from_string(f'<mujoco><asset><mesh name="m" file="{mesh}"/></asset><worldbody><body>'
                                     '<freejoint/><geom type="mesh" mesh="m"/></body></worldbody></mujoco>')  # fmt: skip


def test_the_texture_coordinate_warning_is_silenced(tmp_path: Path) -> None:
    mesh = tmp_path / "tet.obj"
    mesh.write_text(OBJ)
    with warnings.catch_warnings(record=True) as plain:
        warnings.simplefilter("always")
        want = _spec(mesh).compile()
    assert any("texture coordinate" in str(w.message) for w in plain)  # what MuJoCo says without it
    with warnings.catch_warnings(record=True) as quiet:
        warnings.simplefilter("always")
        got = compile_spec(_spec(mesh))
    assert [str(w.message) for w in quiet] == []
    assert got.nmeshvert == want.nmeshvert == 4 and np.allclose(got.body_mass, want.body_mass)
