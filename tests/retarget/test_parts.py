"""Retargeting's contact terms on an articulated object: the moving part, posed per frame, is a surface
the hand must not penetrate, beside the base (`ik_rows.PartTrack`, `pipeline.moving_parts`)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import torch

from tests.human.arctic_layout import URDF, box_obj
from unibyd.human.demo import HandTrack, HumanDemo
from unibyd.human.object_urdf import read_object_urdf
from unibyd.retarget.contact import SdfGrid
from unibyd.retarget.ik_rows import Contact, penetration_depth
from unibyd.retarget.pipeline import moving_parts


def _demo(tmp_path: Path) -> HumanDemo:
    (tmp_path / "box").mkdir()
    box_obj(tmp_path / "box" / "bottom.obj", [-0.1, -0.1, 0.0], [0.1, 0.1, 0.1])
    box_obj(tmp_path / "box" / "top.obj", [0.0, -0.1, 0.1], [0.2, 0.1, 0.11])
    (tmp_path / "box" / "box.urdf").write_text(URDF.format(name="box"))
    obj = read_object_urdf(tmp_path / "box" / "box.urdf")
    t = 2
    hand = HandTrack("right", np.full((t, 21, 3), 0.5), np.full((t, 3), 0.5), np.tile([1.0, 0, 0, 0], (t, 1)))
    return HumanDemo(
        hands=(hand,), obj_pos=np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0]]), obj_quat=np.tile([1.0, 0, 0, 0], (t, 1)),
        obj=obj, fps=30.0, obj_angle=np.array([0.0, np.pi / 2]), path=tmp_path / "d.npz",
    )  # fmt: skip


def test_a_point_inside_the_turned_lid_penetrates_it_and_not_the_base(tmp_path: Path) -> None:
    demo = _demo(tmp_path)
    shape = demo.shape()
    (part,) = moving_parts(demo, shape, 0.005)
    # frame 1: the base moved 0.3 along x, the lid turned a quarter about -z: it lies over y in (-0.2, 0)
    np.testing.assert_allclose(part.pos.numpy(), [[0.0, 0.0, 0.0], [0.3, 0.0, 0.0]])
    base = SdfGrid.build(shape, step=0.005).torch()
    contact = Contact(
        sdf=base, obj_pos=torch.as_tensor(demo.obj_pos), obj_rot=torch.eye(3, dtype=torch.float64).expand(2, 3, 3),
        table=None, body=torch.zeros(1, dtype=torch.long), local=torch.zeros((1, 3), dtype=torch.float64),
        radius=shape.radius,
    )  # fmt: skip
    prob: Any = SimpleNamespace(contact=contact, cfg=SimpleNamespace(penetration_margin=0.0))  # what it reads
    point = torch.tensor([[0.3 + 0.05, -0.15, 0.105]], dtype=torch.float64)  # mid-lid, 5 mm into it
    frames = torch.tensor([1])
    assert float(penetration_depth(prob, point, frames)[0]) == pytest.approx(0.0, abs=1e-9)  # base only: clear
    prob.contact = dataclasses.replace(contact, parts=(part,))
    assert float(penetration_depth(prob, point, frames)[0]) == pytest.approx(0.005, abs=0.002)  # the grid's error
    closed = torch.tensor([[0.05, 0.05, 0.105]], dtype=torch.float64)  # frame 0: the closed lid is there
    assert float(penetration_depth(prob, closed, torch.tensor([0]))[0]) == pytest.approx(0.005, abs=0.002)
    rigid = dataclasses.replace(demo, obj=dataclasses.replace(demo.obj, joint=None), obj_angle=None)
    assert moving_parts(rigid, rigid.shape(), 0.005) == ()
