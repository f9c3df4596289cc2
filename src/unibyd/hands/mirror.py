"""Mirror a hand (right <-> left) by reflecting it through a plane of its root frame.

Let `M = diag(±1)` be the reflection that negates axis `k` of the root frame. Every frame `F` of the
tree (relative to its parent) becomes `M F M`, which is again a rotation, and every local vector `v`
(positions, slide axes) becomes `M v`; hinge axes are pseudo-vectors and become `-M a`, so the same
joint angle gives the mirrored configuration (`q_left = q_right`). A point `X` of a mesh in its own
frame becomes `M X`, i.e. the mesh `scale` is negated along `k` (MuJoCo flips the faces itself).
Primitives are symmetric in their own frame, so for them the frame change is all.
"""

from __future__ import annotations

import mujoco
import numpy as np

from unibyd.hands.geometry import FloatArray


def _reflect_vec(v: FloatArray, k: int) -> FloatArray:
    out = np.array(v, dtype=np.float64)
    out[k] = -out[k]
    return out


def _reflect_quat(q: FloatArray, k: int) -> FloatArray:
    """Quaternion (w, x, y, z) of `M R M`: the vector part keeps component k and negates the others."""
    out = np.array(q, dtype=np.float64)
    for i in range(3):
        if i != k:
            out[1 + i] = -out[1 + i]
    return out


def _resolve(spec: mujoco.MjSpec, element: object) -> None:
    """Replace an alternative orientation (euler, axis-angle, ...) by the quaternion it means."""
    alt = element.alt  # type: ignore[attr-defined]
    if alt.type != mujoco.mjtOrientation.mjORIENTATION_QUAT:
        quat = mujoco.MjSpec.resolve_orientation(spec.compiler.degree, spec.compiler.eulerseq, alt)
        element.quat = np.array(quat)  # type: ignore[attr-defined]
        alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT


def mirror_spec(spec: mujoco.MjSpec, axis: int) -> mujoco.MjSpec:
    """A mirrored copy of `spec` (reflection through the plane normal to root-frame `axis`)."""
    out = spec.copy()
    k = axis
    for body in out.bodies:
        if body.name == "world":
            continue
        _resolve(out, body)
        body.pos = _reflect_vec(body.pos, k)
        body.quat = _reflect_quat(body.quat, k)
        if body.ialt.type != mujoco.mjtOrientation.mjORIENTATION_QUAT:
            quat = mujoco.MjSpec.resolve_orientation(out.compiler.degree, out.compiler.eulerseq, body.ialt)
            body.iquat = np.array(quat)
            body.ialt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
        body.ipos = _reflect_vec(body.ipos, k)
        body.iquat = _reflect_quat(body.iquat, k)
        if not np.isnan(body.fullinertia[0]):
            # full inertia (ixx, iyy, izz, ixy, ixz, iyz): products with axis k change sign
            fi = np.array(body.fullinertia)
            pairs = {3: (0, 1), 4: (0, 2), 5: (1, 2)}
            for idx, (a, b) in pairs.items():
                if k in (a, b):
                    fi[idx] = -fi[idx]
            body.fullinertia = fi
    for element in [*out.geoms, *out.sites, *out.frames]:
        _resolve(out, element)
        element.pos = _reflect_vec(element.pos, k)
        element.quat = _reflect_quat(element.quat, k)
        fromto = getattr(element, "fromto", None)
        if fromto is not None and not np.isnan(fromto[0]):
            ft = np.array(fromto)
            element.fromto = np.concatenate([_reflect_vec(ft[:3], k), _reflect_vec(ft[3:], k)])
    for joint in out.joints:
        joint.pos = _reflect_vec(joint.pos, k)
        axis_vec = _reflect_vec(joint.axis, k)
        joint.axis = -axis_vec if joint.type == mujoco.mjtJoint.mjJNT_HINGE else axis_vec
    for mesh in out.meshes:
        scale = np.array(mesh.scale)
        scale[k] = -scale[k]  # X -> M X in the mesh frame, matching the geom frame M R M
        mesh.scale = scale
    return out
