"""Type stub of throwsim._core, the native module (python/src/lib.rs). Use the package's
API (throwsim.Arm, ...): these functions take the command line's arguments already
normalised and return plain dictionaries of arrays."""

import os
from typing import Any, Optional, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, os.PathLike]
#: "NAME=ON[:OFF]" or (name, on, off).
_MuscleArg = Union[str, tuple[str, float, Optional[float]]]
#: "PATH=VALUE" or (path, value).
_SetArg = Union[str, tuple[str, Union[bool, float, str]]]

THROW_RTOL: float
BATCH_RTOL: float
BATCH_METHOD: str
PER_INTERVAL: int
MAX_PER_INTERVAL: int
MAX_THREADS: int
RESULT_COLUMNS: list[str]
COMPILED_STRUCTURE: str
ISA: str
VERSION: str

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
        muscles: list[_MuscleArg],
        sets: list[_SetArg],
        method: str,
        rtol: float,
        per_interval: int,
        gradient: bool = False,
        wrt: list[str] = [],
    ) -> dict[str, Any]:
        """Keys: json (the --json text, with --gradient's keys when gradient), time_s, joint_angle_rad, joint_velocity_rad_s,
        muscle_torque_nm, activation, ball_position_m, ball_velocity_m_s,
        release_sample, table_columns, table."""
    def batch(
        self,
        columns: list[str],
        values: npt.NDArray[np.float64],
        muscles: list[_MuscleArg],
        sets: list[_SetArg],
        method: str,
        rtol: float,
        threads: int,
    ) -> dict[str, Any]:
        """Keys: columns, index, values, and the batch CSV's result columns."""

def run_experiment(
    path: _Path,
    shard: Optional[str] = None,
    out: Optional[_Path] = None,
    threads: int = 0,
    progress: bool = False,
    allow_large: bool = False,
) -> dict[str, Any]: ...
def merge(path: _Path, shards: list[_Path], out: _Path) -> int: ...
