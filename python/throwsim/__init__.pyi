"""Type stub of the public API of throwsim (docstrings in __init__.py).

`Throw`'s attributes are the keys of `throwsim throw --json`: python/tests/test_stub.py
checks that they are, and that every name of `__all__` is declared here.
"""

import os
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

__version__: str
THROW_RTOL: float
BATCH_METHOD: str
BATCH_RTOL: float
PER_INTERVAL: int
MAX_THREADS: int
RESULT_COLUMNS: tuple[str, ...]
COMPILED_STRUCTURE: str
ISA: str

_Path = Union[str, os.PathLike]
_Time = float
#: {"SE": 0.2, "SF": (0.0, 0.1), "WF": [(0.0, 0.1), 0.3]}, or "NAME=ON[:OFF]" strings.
Muscles = Union[
    Mapping[str, Union[_Time, tuple[_Time, _Time], list[Union[_Time, tuple[_Time, _Time]]]]],
    Sequence[str],
    str,
    None,
]
#: {"muscles.SE.mmax_nm": 88}, or "PATH=VALUE" strings.
Sets = Union[Mapping[str, Union[float, bool, str]], Sequence[str], str, None]

class Trajectory:
    joints: list[str]
    muscles: list[str]
    time_s: npt.NDArray[np.float64]
    joint_angle_rad: npt.NDArray[np.float64]
    joint_velocity_rad_s: npt.NDArray[np.float64]
    muscle_torque_nm: npt.NDArray[np.float64]
    activation: npt.NDArray[np.float64]
    ball_position_m: npt.NDArray[np.float64]
    ball_velocity_m_s: npt.NDArray[np.float64]
    release_sample: int
    columns: list[str]
    table: npt.NDArray[np.float64]
    def __len__(self) -> int: ...
    def to_pandas(self) -> Any: ...

class Throw:
    # The keys of `throwsim throw --json`, with JSON's values.
    release_time_s: float
    range_m: float
    release_speed_m_s: float
    release_angle_deg: float
    release_position_m: list[float]
    release_velocity_m_s: list[float]
    joint_angles_rad: list[float]
    joint_velocities_rad_s: list[float]
    acceptable: bool
    violations: list[dict[str, Any]]
    release_at_end: bool
    peak_torque_nm: list[float]
    peak_torque_time_s: list[float]
    work: dict[str, int]
    spec: str
    method: str
    rtol: float
    joints: list[str]
    muscles: list[str]
    schedule: list[str]
    muscle_work: list[dict[str, Any]]
    segments_at_release: list[dict[str, Any]]
    endpoint_speeds: list[dict[str, Any]]
    energy_gain_j: float
    viscous_work_j: float
    # With gradient=True (`throw --gradient`) only.
    gradient: dict[str, Optional[float]]
    gradient_not_differentiable: dict[str, str]
    gradient_one_sided: list[str]
    limit_margins: list[dict[str, Any]]
    gradient_solves: int
    gradient_work: dict[str, int]
    # Not in the JSON: the motion.
    trajectory: Trajectory
    def to_dict(self) -> dict[str, Any]: ...
    def to_pandas(self) -> Any: ...

class Batch:
    columns: list[str]
    index: npt.NDArray[np.int64]
    values: npt.NDArray[np.float64]
    status: npt.NDArray[np.str_]
    release_time_s: npt.NDArray[np.float64]
    range_m: npt.NDArray[np.float64]
    release_speed_m_s: npt.NDArray[np.float64]
    release_angle_deg: npt.NDArray[np.float64]
    acceptable: npt.NDArray[np.bool_]
    first_violation: npt.NDArray[np.str_]
    steps_accepted: npt.NDArray[np.int64]
    steps_rejected: npt.NDArray[np.int64]
    rhs_evals: npt.NDArray[np.int64]
    jacobian_evals: npt.NDArray[np.int64]
    failure: npt.NDArray[np.str_]
    release_at_end: npt.NDArray[np.bool_]
    def __len__(self) -> int: ...
    @property
    def ok(self) -> npt.NDArray[np.bool_]: ...
    def to_dict(self) -> dict[str, npt.NDArray[Any]]: ...
    def to_pandas(self) -> Any: ...

class ExperimentRun:
    experiment: str
    out: str
    columns: list[str]
    total: int
    acceptable: int
    unacceptable: int
    failed: int
    resumed: int
    elapsed_s: float
    best: Optional[dict[str, Any]]
    notes: list[str]
    text: str
    def to_pandas(self) -> Any: ...

class Arm:
    def __init__(self, spec: Optional[_Path] = None) -> None: ...
    @property
    def spec(self) -> str: ...
    @property
    def name(self) -> str: ...
    @property
    def joints(self) -> list[str]: ...
    @property
    def muscles(self) -> list[str]: ...
    def throw(
        self,
        muscles: Muscles = None,
        set: Sets = None,
        method: str = "rodas5p",
        rtol: float = ...,
        per_interval: int = ...,
        gradient: bool = False,
        wrt: Sequence[str] = (),
    ) -> Throw: ...
    def batch(
        self,
        columns: Union[str, Sequence[str]],
        values: npt.ArrayLike,
        *,
        muscles: Muscles = None,
        set: Sets = None,
        method: str = ...,
        rtol: float = ...,
        threads: int = 0,
    ) -> Batch: ...

def run_experiment(
    path: _Path,
    shard: Union[str, tuple[int, int], None] = None,
    out: Optional[_Path] = None,
    *,
    threads: int = 0,
    progress: bool = False,
    allow_large: bool = False,
) -> ExperimentRun: ...
def merge(path: _Path, shards: Sequence[_Path], out: _Path) -> int: ...
