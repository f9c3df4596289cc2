"""Penetration geometry: the object's distance grid and the hand's surface samples."""

from __future__ import annotations

import mujoco
import numpy as np
import torch

from tests.retarget.conftest import hand
from unibyd.human.objects import ObjectGeometry, ObjectShape
from unibyd.retarget.contact import SdfGrid, hand_surface_points, primitive_surface


def test_grid_matches_the_exact_box_distance() -> None:
    half = np.array([0.03, 0.02, 0.05])
    shape = ObjectShape(ObjectGeometry("box", kind="box", size=tuple(half)))
    grid = SdfGrid.build(shape, step=0.002).torch()
    rng = np.random.default_rng(0)
    pts = rng.uniform(-(half + 0.025), half + 0.025, (3000, 3))  # inside the grid (30 mm padding)
    q = np.abs(pts) - half
    exact = np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)  # box SDF by hand
    dist, _ = grid.query(torch.tensor(pts))
    inside_grid = np.isfinite(dist.numpy())
    assert inside_grid.all()
    near = inside_grid & (np.abs(exact) < 0.02)
    np.testing.assert_allclose(dist.numpy()[near], exact[near], atol=1.5e-3)  # trilinear on a 2 mm grid
    # the gradient is the outward normal away from edges: +x on the +x face
    face = torch.tensor([[0.035, 0.0, 0.0]])
    np.testing.assert_allclose(grid.query(face)[1].numpy()[0], [1, 0, 0], atol=0.05)
    assert np.isinf(grid.query(torch.tensor([[1.0, 0, 0]]))[0].item())  # outside the grid: far
    # the one-channel queries (the IK's culling and rows) equal the four-channel one
    far = torch.tensor([[1.0, 0, 0], [0.0, 0.0, 0.0]])
    torch.testing.assert_close(grid.distance(far), grid.query(far)[0], rtol=0, atol=0)
    torch.testing.assert_close(grid.distance(torch.tensor(pts)), dist, rtol=0, atol=1e-15)
    torch.testing.assert_close(grid.gradient(torch.tensor(pts)), grid.query(torch.tensor(pts))[1], rtol=0, atol=1e-15)


def test_primitive_samples_lie_on_the_surface_densely() -> None:
    g = mujoco.mjtGeom
    r, h = 0.01, 0.03
    caps = primitive_surface(int(g.mjGEOM_CAPSULE), np.array([r, h, 0]), 0.004)
    axis = np.clip(caps[:, 2], -h, h)
    np.testing.assert_allclose(
        np.linalg.norm(caps - np.column_stack([0 * axis, 0 * axis, axis]), axis=1), r, atol=1e-12
    )
    cyl = primitive_surface(int(g.mjGEOM_CYLINDER), np.array([r, h, 0]), 0.004)
    on_side = np.isclose(np.linalg.norm(cyl[:, :2], axis=1), r)
    on_cap = np.isclose(np.abs(cyl[:, 2]), h) & (np.linalg.norm(cyl[:, :2], axis=1) <= r + 1e-12)
    assert np.all(on_side | on_cap)
    # a point in the middle of the side is within the spacing of a sample (the old sampling missed it)
    assert np.linalg.norm(cyl - [r, 0, 0.001], axis=1).min() < 0.004
    box = primitive_surface(int(g.mjGEOM_BOX), np.array([0.02, 0.01, 0.005]), 0.003)
    assert np.all(np.isclose(np.abs(box), [0.02, 0.01, 0.005]).any(axis=1))


def test_hand_points_are_on_collision_geoms_of_every_link() -> None:
    h = hand("five_finger_dexterous")
    body, local = hand_surface_points(h)
    m = h.model
    collide = {int(m.geom_bodyid[g]) for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]}
    assert set(body.tolist()) == collide
    assert len(body) == len(local) and np.all(np.isfinite(local))


def test_distance_grid_is_cached_on_disk() -> None:
    from unibyd.retarget import pipeline

    shape = ObjectShape(ObjectGeometry("ball", kind="sphere", size=(0.03,)))
    first = pipeline.object_sdf(shape, 0.004)
    pipeline._SDF_CACHE.clear()
    files = list((pipeline.default_cache_dir().parent / "sdf").glob("*.npz"))
    assert files, "the grid was not written"
    again = pipeline.object_sdf(shape, 0.004)
    assert torch.equal(first.data, again.data)
    # a sphere's grid by hand: |p| - r at a node
    node = first.origin + first.step * torch.tensor([5.0, 7.0, 9.0], dtype=torch.float64)
    np.testing.assert_allclose(first.query(node[None])[0].item(), float(torch.linalg.norm(node)) - 0.03, atol=1e-12)
