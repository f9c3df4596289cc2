# Stub of mujoco.rollout (a pure-Python module that pybind11-stubgen does not cover); copied into
# typings/mujoco by `make type`.
from collections.abc import Sequence

import numpy as np

from mujoco._structs import MjData, MjModel

class Rollout:
    rollout_: object | None
    def __init__(self, *, nthread: int | None = None) -> None: ...
    def __enter__(self) -> Rollout: ...
    def __exit__(self, *args: object) -> None: ...
    def close(self) -> None: ...
    def rollout(
        self,
        model: MjModel | Sequence[MjModel],
        data: MjData | Sequence[MjData],
        initial_state: np.ndarray,
        control: np.ndarray | None = None,
        *,
        control_spec: int = ...,
        skip_checks: bool = False,
        nstep: int | None = None,
        initial_warmstart: np.ndarray | None = None,
        state: np.ndarray | None = None,
        sensordata: np.ndarray | None = None,
        chunk_size: int | None = None,
    ) -> tuple[np.ndarray, np.ndarray]: ...

def rollout(
    model: MjModel | Sequence[MjModel],
    data: MjData | Sequence[MjData],
    initial_state: np.ndarray,
    control: np.ndarray | None = None,
    **kwargs: object,
) -> tuple[np.ndarray, np.ndarray]: ...
