"""throwsim: simulated overarm throws of a model arm, from Python.

The Rust code of the ``throwsim`` command does the work (generated equations of motion,
Rosenbrock integration, batches of throws in SIMD lanes on all cores); this package
calls it and hands back NumPy arrays. Nothing is simulated, judged or checked in
Python: a throw's numbers, a batch's rows and every error message are the command's.

>>> import throwsim
>>> arm = throwsim.Arm()                 # the bundled arm, as `throwsim throw` finds it
>>> t = arm.throw()                      # the spec's schedule: the thesis's optimal throw
>>> t.range_m, t.release_time_s, t.acceptable
>>> t.trajectory.joint_angle_rad         # (samples, joints) NumPy array
>>> b = arm.batch(["SE.on_s"], [[0.2], [0.25], [0.3]])
>>> b.range_m                            # one per row, in row order

Errors are ``ValueError`` for bad input (the command's exit code 2) and
``RuntimeError`` for a failure inside (exit code 1), with the command's message, which
names the command-line argument a value stands for: ``muscles={"SE": 5}`` fails with
``--muscle SE=5: ...``, ``rtol=1`` with ``--rtol 1: ...``.

Not here yet: gradients of a throw (``arm.throw(..., gradient=True)``) wait for the
"Exact gradients of a throw" work in the Rust code, which has not landed.
"""

from __future__ import annotations

import copy
import json
import numbers
import os
from collections.abc import Mapping
from typing import Any, Optional, Sequence, Union

import numpy as np

from . import _core

__version__: str = _core.VERSION

#: The relative tolerance of a throw when none is given (`throwsim throw --rtol`).
THROW_RTOL: float = _core.THROW_RTOL
#: The method and relative tolerance of a batch when none is given (an experiment's
#: ``solver`` default).
BATCH_METHOD: str = _core.BATCH_METHOD
BATCH_RTOL: float = _core.BATCH_RTOL
#: Samples per release interval (1 ms) for a throw's analyses (`--per-interval`).
PER_INTERVAL: int = _core.PER_INTERVAL
#: Most threads a batch may ask for (0: all cores).
MAX_THREADS: int = _core.MAX_THREADS
#: The result columns of a batch's rows, as in its CSV.
RESULT_COLUMNS: tuple = tuple(_core.RESULT_COLUMNS)
#: The structure of the arm whose equations this package was built with.
COMPILED_STRUCTURE: str = _core.COMPILED_STRUCTURE
#: The instruction-set level the lane kernels run at here (``baseline``, ``avx2``,
#: ``avx512``): the widest this CPU has, or the one THROWSIM_ISA forces. The numbers do
#: not depend on it.
ISA: str = _core.ISA

__all__ = [
    "Arm",
    "Throw",
    "Trajectory",
    "Batch",
    "ExperimentRun",
    "run_experiment",
    "merge",
    "THROW_RTOL",
    "BATCH_METHOD",
    "BATCH_RTOL",
    "PER_INTERVAL",
    "MAX_THREADS",
    "RESULT_COLUMNS",
    "COMPILED_STRUCTURE",
    "ISA",
]

Muscles = Union[Mapping, Sequence[str], str, None]
Sets = Union[Mapping, Sequence[str], str, None]


def _pandas():
    try:
        import pandas
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("to_pandas() needs pandas: pip install pandas") from e
    return pandas


def _read_csv(path):
    """A CSV read with pandas, its numbers exactly (pandas before 3 needs asking)."""
    pandas = _pandas()
    if int(pandas.__version__.split(".")[0]) >= 3:
        return pandas.read_csv(path)
    return pandas.read_csv(path, float_precision="round_trip")


def _time(name: str, x: Any) -> float:
    if isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_)):
        return float(x)
    raise ValueError(
        f"muscles[{name!r}]: {x!r} is not a time in s "
        "(expected ON, (ON, OFF) or a list of them)"
    )


def _muscle_args(muscles: Muscles) -> list:
    """``{"SE": 0.2, "SF": (0.0, 0.1), "WF": [(0, 0.1), 0.3]}`` as (name, on, off)
    entries, in order; strings (``"SE=0.2"``, as ``--muscle`` takes them) as they are."""
    if muscles is None:
        return []
    if isinstance(muscles, str):
        return [muscles]
    if isinstance(muscles, Mapping):
        out = []
        for name, value in muscles.items():
            for act in value if isinstance(value, list) else [value]:
                if isinstance(act, tuple):
                    if len(act) != 2:
                        raise ValueError(
                            f"muscles[{name!r}]: {act!r}: expected (ON, OFF), times in s"
                        )
                    on, off = act
                    out.append((str(name), _time(name, on), _time(name, off)))
                else:
                    out.append((str(name), _time(name, act), None))
        return out
    entries = list(muscles)
    for e in entries:
        if not isinstance(e, str):
            raise ValueError(
                f"muscles: {e!r}: give a dict {{name: ON or (ON, OFF)}} or "
                "strings NAME=ON[:OFF]"
            )
    return entries


def _set_args(sets: Sets) -> list:
    """``{"muscles.SE.mmax_nm": 88}`` as (path, value) pairs; strings
    (``"muscles.SE.mmax_nm=88"``, as ``--set`` takes them) as they are."""
    if sets is None:
        return []
    if isinstance(sets, str):
        return [sets]
    if isinstance(sets, Mapping):
        out = []
        for path, value in sets.items():
            if isinstance(value, (bool, np.bool_)):
                value = bool(value)
            elif isinstance(value, numbers.Real):
                value = float(value)
            elif not isinstance(value, str):
                raise ValueError(
                    f"set[{path!r}]: {value!r} is not a number or a boolean"
                )
            out.append((str(path), value))
        return out
    entries = list(sets)
    for e in entries:
        if not isinstance(e, str):
            raise ValueError(
                f"set: {e!r}: give a dict {{path: value}} or strings PATH=VALUE"
            )
    return entries


class Trajectory:
    """The sampled motion of a throw, every array with one row per sample.

    Attributes:
        time_s: (samples,) the sample times (s), ``per_interval`` per 1 ms.
        joint_angle_rad, joint_velocity_rad_s: (samples, joints), θ and θ̇ of each
            joint relative to the proximal segment, in ``joints`` order.
        muscle_torque_nm, activation: (samples, muscles), each muscle's
            M_total = M_SEC + M_PEC (N·m, in its action frame) and ACT (0 to 1), in
            ``muscles`` order.
        ball_position_m, ball_velocity_m_s: (samples, 2), x forward and y up from the
            shoulder.
        release_sample: the index of the release.
        columns, table: every analysis of the throw at every sample, ``table`` of shape
            (samples, len(columns)), with the columns of ``throwsim throw --out``'s
            trajectory.csv (which keeps every 1 ms only).
    """

    def __init__(self, d: dict, joints: list, muscles: list):
        self.joints: list = list(joints)
        self.muscles: list = list(muscles)
        self.time_s: np.ndarray = d["time_s"]
        self.joint_angle_rad: np.ndarray = d["joint_angle_rad"]
        self.joint_velocity_rad_s: np.ndarray = d["joint_velocity_rad_s"]
        self.muscle_torque_nm: np.ndarray = d["muscle_torque_nm"]
        self.activation: np.ndarray = d["activation"]
        self.ball_position_m: np.ndarray = d["ball_position_m"]
        self.ball_velocity_m_s: np.ndarray = d["ball_velocity_m_s"]
        self.release_sample: int = d["release_sample"]
        self.columns: list = list(d["table_columns"])
        self.table: np.ndarray = d["table"]

    def __len__(self) -> int:
        return len(self.time_s)

    def to_pandas(self):
        """Every analysis at every sample as a pandas DataFrame, with the columns of
        trajectory.csv (``t_s`` first). Needs pandas."""
        return _pandas().DataFrame(self.table, columns=self.columns)

    def __repr__(self) -> str:
        return f"Trajectory({len(self)} samples, {len(self.columns)} columns)"


class Throw:
    """One throw: its fields are the keys of ``throwsim throw --json`` (``range_m``,
    ``release_time_s``, ``release_speed_m_s``, ``release_angle_deg``,
    ``release_position_m``, ``release_velocity_m_s``, ``joint_angles_rad``,
    ``joint_velocities_rad_s`` at release, ``acceptable``, ``violations``,
    ``release_at_end``, ``peak_torque_nm``, ``peak_torque_time_s``, ``work``, ``spec``,
    ``method``, ``rtol``, ``joints``, ``muscles``, ``schedule``, ``muscle_work``,
    ``segments_at_release``, ``endpoint_speeds``, ``energy_gain_j``,
    ``viscous_work_j``), with the values of that JSON object (lists and dicts as JSON
    reads them); ``to_dict()`` is that object. ``trajectory`` is the motion as NumPy
    arrays (:class:`Trajectory`)."""

    def __init__(self, obj: dict, trajectory: Trajectory):
        self._obj = obj
        self.__dict__.update(copy.deepcopy(obj))
        self.trajectory: Trajectory = trajectory

    def to_dict(self) -> dict:
        """The ``throwsim throw --json`` object of this throw (a copy)."""
        return copy.deepcopy(self._obj)

    def to_pandas(self):
        """The trajectory as a pandas DataFrame (:meth:`Trajectory.to_pandas`)."""
        return self.trajectory.to_pandas()

    def __repr__(self) -> str:
        return (
            f"Throw(range_m={self.range_m:.3f}, release_time_s={self.release_time_s:.3f}, "
            f"acceptable={self.acceptable})"
        )


class Batch:
    """The rows of a batch, each column a NumPy array in row order, named as the
    columns of a batch's CSV:

    - ``index`` (int64) and ``values`` ((rows, inputs) float64, the inputs in
      ``columns`` order, named as an experiment's grid variables);
    - ``status`` ("ok" or "failed"), ``release_time_s``, ``range_m``,
      ``release_speed_m_s``, ``release_angle_deg`` (float64), ``acceptable`` (bool),
      ``first_violation`` (str, "" if none), ``steps_accepted``, ``steps_rejected``,
      ``rhs_evals``, ``jacobian_evals`` (int64), ``failure`` (str, "" if ok),
      ``release_at_end`` (bool).

    A failed row (inputs that break a rule of the spec, an integration that fails) has
    NaN in the float columns, -1 in the counts and False in the booleans, and its reason
    in ``failure``: a CSV leaves those fields empty.
    """

    def __init__(self, d: dict):
        self.columns: list = list(d["columns"])
        self.index: np.ndarray = d["index"]
        self.values: np.ndarray = d["values"]
        self.status: np.ndarray = np.array(d["status"], dtype=str)
        self.release_time_s: np.ndarray = d["release_time_s"]
        self.range_m: np.ndarray = d["range_m"]
        self.release_speed_m_s: np.ndarray = d["release_speed_m_s"]
        self.release_angle_deg: np.ndarray = d["release_angle_deg"]
        self.acceptable: np.ndarray = d["acceptable"]
        self.first_violation: np.ndarray = np.array(d["first_violation"], dtype=str)
        self.steps_accepted: np.ndarray = d["steps_accepted"]
        self.steps_rejected: np.ndarray = d["steps_rejected"]
        self.rhs_evals: np.ndarray = d["rhs_evals"]
        self.jacobian_evals: np.ndarray = d["jacobian_evals"]
        self.failure: np.ndarray = np.array(d["failure"], dtype=str)
        self.release_at_end: np.ndarray = d["release_at_end"]

    def __len__(self) -> int:
        return len(self.index)

    @property
    def ok(self) -> np.ndarray:
        """Rows whose throw was simulated (``status == "ok"``)."""
        return self.status == "ok"

    def to_dict(self) -> dict:
        """The columns of the batch's CSV (``index``, the inputs by name, the results)
        as arrays."""
        d: dict = {"index": self.index}
        for j, name in enumerate(self.columns):
            d[name] = self.values[:, j]
        for name in RESULT_COLUMNS:
            d[name] = getattr(self, name)
        return d

    def to_pandas(self):
        """The rows as a pandas DataFrame with the CSV's columns. Needs pandas."""
        return _pandas().DataFrame(self.to_dict())

    def __repr__(self) -> str:
        return f"Batch({len(self)} rows, {int(self.acceptable.sum())} acceptable)"


class ExperimentRun:
    """What ``throwsim batch`` reports of a run: ``experiment`` (its name), ``out``
    (the CSV written, beside it its ``.meta.json``), ``columns`` (the grid variables),
    ``total``, ``acceptable``, ``unacceptable``, ``failed``, ``resumed`` (rows already
    in the file), ``elapsed_s``, ``best`` (``None``, or a dict of the best acceptable
    throw's ``index``, ``values``, ``range_m`` and ``release_time_s``), ``notes`` (the
    estimate of a large batch) and ``text``, the summary the command prints
    (``str(run)``)."""

    def __init__(self, d: dict):
        self.experiment: str = d["experiment"]
        self.out: str = d["out"]
        self.columns: list = list(d["columns"])
        self.total: int = d["total"]
        self.acceptable: int = d["acceptable"]
        self.unacceptable: int = d["unacceptable"]
        self.failed: int = d["failed"]
        self.resumed: int = d["resumed"]
        self.elapsed_s: float = d["elapsed_s"]
        self.best: Optional[dict] = d["best"]
        self.notes: list = list(d["notes"])
        self.text: str = d["text"]

    def to_pandas(self):
        """The CSV written, read with pandas (numbers read back exactly). Needs
        pandas."""
        return _read_csv(self.out)

    def __str__(self) -> str:
        return self.text

    def __repr__(self) -> str:
        return f"ExperimentRun({self.experiment!r}, {self.total} throws in {self.out!r})"


class Arm:
    """The arm a spec describes, simulated with the equations compiled into this
    package.

    ``Arm()`` is the bundled arm as the command finds it: ``model-spec/arm.ron`` of the
    project the working directory is in, read now (so an edited number is used without a
    rebuild), else the copy built into the package (``spec`` then is ``"built-in
    model-spec/arm.ron"``). ``Arm(path)`` reads that spec. A spec of another structure
    than the compiled one (segments, which muscles cross which joint, the convention
    switches) raises ``ValueError`` with both structures and how to rebuild:
    ``THROWSIM_SPEC=path/to/spec.ron pip install .`` from the repository.
    """

    def __init__(self, spec: Union[str, os.PathLike, None] = None):
        self._arm = _core.Arm(spec)

    @property
    def spec(self) -> str:
        """The spec as the command names it (``model-spec/arm.ron``, a path, or
        ``built-in model-spec/arm.ron``)."""
        return self._arm.spec

    @property
    def name(self) -> str:
        return self._arm.name

    @property
    def joints(self) -> list:
        """The joints' names, proximal first."""
        return self._arm.joints

    @property
    def muscles(self) -> list:
        """The muscles' names, in the spec's order."""
        return self._arm.muscles

    def throw(
        self,
        muscles: Muscles = None,
        set: Sets = None,
        method: str = "rodas5p",
        rtol: float = THROW_RTOL,
        per_interval: int = PER_INTERVAL,
        gradient: bool = False,
        wrt: Sequence[str] = (),
    ) -> Throw:
        """Simulate one throw, as ``throwsim throw`` does.

        Args:
            muscles: replace muscles' schedules, as ``--muscle``: ``{"SE": 0.2}`` (on at
                0.2 s), ``{"SF": (0.0, 0.1)}`` (on at 0, off at 0.1 s), ``{"SF": [(0,
                0.1), 0.235]}`` (switched on twice); or strings ``"SE=0.2"``. A muscle
                not named keeps the spec's schedule.
            set: override numbers of the spec, as ``--set``:
                ``{"muscles.SE.mmax_nm": 88, "segments.forearm.mass_kg": 1.4}``.
            method: rodas5p, rodas4, ros3p or rosenbrock23.
            rtol: the integrator's relative tolerance (absolute: rtol/100).
            per_interval: samples per release interval (1 ms) kept for the analyses
                and the trajectory (1 to 1000): work is a quadrature of power on this
                grid.
            gradient: also differentiate the range with respect to every on and off
                time, as ``--gradient``: the throw gets ``gradient`` (d range_m / d time
                in m/s, keyed ``"SE.on_s"``, ``"SF.off_s"``, ...; ``None`` where it has no
                derivative), ``gradient_not_differentiable`` (why),
                ``gradient_one_sided`` (times at 0, differentiated to later times),
                ``limit_margins`` (each Table M3 limit's margin with its derivatives),
                ``gradient_solves`` and ``gradient_work`` (docs/gradients.md).
            wrt: also differentiate the range with respect to these spec numbers, as
                ``--wrt``: ``["muscles.SE.mmax_nm", "muscles.EE.sexm_deg"]`` (implies
                ``gradient``); their derivatives (m per the number's spec unit) join
                ``gradient`` and each margin's, keyed by the path.

        Returns:
            a :class:`Throw`, ``to_dict()`` equal to ``throwsim throw --json`` with the
            same arguments.

        Raises:
            ValueError: bad input (the command's message: ``--muscle XX=0.1: no muscle
                named "XX" ...``), or a throw that reaches no range.
            RuntimeError: an integration that gives up.

        The GIL is released while the throw (and its gradient) is integrated.
        """
        d = self._arm.throw(
            _muscle_args(muscles),
            _set_args(set),
            method,
            float(rtol),
            int(per_interval),
            bool(gradient),
            [str(p) for p in ([wrt] if isinstance(wrt, str) else wrt)],
        )
        obj = json.loads(d["json"])
        return Throw(obj, Trajectory(d, obj["joints"], obj["muscles"]))

    def batch(
        self,
        columns: Union[str, Sequence[str]],
        values: Any,
        *,
        muscles: Muscles = None,
        set: Sets = None,
        method: str = BATCH_METHOD,
        rtol: float = BATCH_RTOL,
        threads: int = 0,
    ) -> Batch:
        """Simulate many throws, one per row of ``values``, as ``throwsim batch``
        computes an experiment's rows: in SIMD lanes on ``threads`` threads with the
        GIL released; each row bit for bit what the command writes for the same inputs.

        Args:
            columns: the inputs each row gives, named as an experiment's grid
                variables: ``"SE.on_s"``, ``"SE.off_s"``, ``"SE.duration_s"``,
                ``"SE[1].on_s"`` (a muscle's second activation),
                ``"set:muscles.SE.mmax_nm"`` (a spec number), ``"scale:PATH"`` (a spec
                number multiplied).
            values: (rows, len(columns)) numbers (a 1-D array for one column); at most
                1,000,000 rows.
            muscles, set: changes to the spec applied before the rows', as in
                :meth:`throw`.
            method, rtol: the integrator; by default an experiment's (rodas5p, 1e-6).
            threads: 0 (all cores) to ``MAX_THREADS``. The rows do not depend on it.

        Returns:
            a :class:`Batch`, its arrays in row order. A row whose inputs break a rule
            of the spec is a failed row, not an error.

        Raises:
            ValueError: bad input: a column that names nothing, two columns on one
                quantity, values of the wrong shape or not finite, a bad method or
                rtol.

        The GIL is released during the batch, so Ctrl-C is seen when it ends.
        """
        if isinstance(columns, str):
            columns = [columns]
        columns = [str(c) for c in columns]
        table = np.asarray(values, dtype=np.float64)
        if table.ndim == 1 and len(columns) == 1:
            table = table.reshape(-1, 1)
        if table.ndim != 2:
            raise ValueError(
                f"values: expected (rows, {len(columns)}) numbers, got shape {table.shape}"
            )
        return Batch(
            self._arm.batch(
                columns,
                table,
                _muscle_args(muscles),
                _set_args(set),
                method,
                float(rtol),
                int(threads),
            )
        )

    def __repr__(self) -> str:
        return f"Arm({self.spec!r})"


def _shard_arg(shard: Any) -> Optional[str]:
    if shard is None or isinstance(shard, str):
        return shard
    if isinstance(shard, tuple) and len(shard) == 2:
        return f"{shard[0]}/{shard[1]}"
    raise ValueError(f"shard={shard!r}: expected \"K/N\" or (K, N), 1 <= K <= N")


def run_experiment(
    path: Union[str, os.PathLike],
    shard: Union[str, tuple, None] = None,
    out: Union[str, os.PathLike, None] = None,
    *,
    threads: int = 0,
    progress: bool = False,
    allow_large: bool = False,
) -> ExperimentRun:
    """Run an experiment file's batch, as ``throwsim batch PATH [--shard K/N] [--out
    OUT] [--threads N]``: the same CSV and ``.meta.json``, resumable (run it again to
    continue an interrupted run), refused before any file is written when something is
    wrong.

    Args:
        path: the experiment file (RON), e.g. ``experiments/chapter3/SHORT1.ron``.
        shard: ``"K/N"`` or ``(K, N)``, 1-based: only part K of N; :func:`merge` joins
            the parts into the file one run would have written.
        out: the CSV; default ``out/<name>.csv`` (``out/<name>.shardKofN.csv``).
        threads: 0 (all cores) to ``MAX_THREADS``.
        progress: print progress lines to standard error, as the command does in a log.
        allow_large: run a batch estimated to take more than a day (``--allow-large``).

    Returns:
        an :class:`ExperimentRun`; ``str()`` of it is what the command prints.

    Raises:
        ValueError: bad input (the command's message), RuntimeError: a failure inside
        (a write failing mid-run).

    The GIL is released during the run, so Ctrl-C is seen when it ends (the file stays
    resumable).
    """
    return ExperimentRun(
        _core.run_experiment(
            path, _shard_arg(shard), out, int(threads), bool(progress), bool(allow_large)
        )
    )


def merge(
    path: Union[str, os.PathLike],
    shards: Sequence[Union[str, os.PathLike]],
    out: Union[str, os.PathLike],
) -> int:
    """Join the shards of an experiment's batch into ``out``, as ``throwsim merge PATH
    SHARDS... --out OUT``: exactly the file (and ``.meta.json``) a single run writes,
    with every shard checked to be this batch's. Returns the number of throws."""
    return _core.merge(path, list(shards), out)

