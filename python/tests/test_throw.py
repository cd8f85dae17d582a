"""One throw from Python against `throwsim throw`: the same JSON object, key for key and
value for value, with and without arguments; the trajectory's arrays are the motion the
JSON reports at release; `to_pandas()` is trajectory.csv."""

import json

import numpy as np
import pytest

import throwsim
from conftest import need, run


def cli_json(cli, *args) -> dict:
    return json.loads(run(cli, "throw", "--json", *args).stdout)


def test_the_default_throw_is_throwsim_throw_json(cli):
    expected = cli_json(cli)
    t = throwsim.Arm().throw()
    got = t.to_dict()
    # Same keys in the same order, same values (floats compared exactly).
    assert list(got) == list(expected)
    assert got == expected
    assert json.dumps(got) == json.dumps(expected)
    # The result's fields are the JSON's keys, with its values.
    fields = {k for k in vars(t) if not k.startswith("_")} - {"trajectory"}
    assert fields == set(expected)
    for key, value in expected.items():
        assert getattr(t, key) == value, key


@pytest.mark.parametrize(
    "kwargs, flags",
    [
        (
            {"muscles": {"SE": 0.15, "EE": 0.2, "WF": 0.22}},
            ["--muscle", "SE=0.15", "--muscle", "EE=0.2", "--muscle", "WF=0.22"],
        ),
        (
            {"muscles": {"SF": [(0.0, 0.1), 0.235]}},
            ["--muscle", "SF=0:0.1", "--muscle", "SF=0.235"],
        ),
        (
            {"set": {"muscles.SE.mmax_nm": 88, "segments.forearm.mass_kg": 1.4}},
            ["--set", "muscles.SE.mmax_nm=88", "--set", "segments.forearm.mass_kg=1.4"],
        ),
        (
            {"muscles": ["SE=0.18"], "method": "rodas4", "rtol": 1e-6, "per_interval": 4},
            ["--muscle", "SE=0.18", "--method", "rodas4", "--rtol", "1e-6", "--per-interval", "4"],
        ),
        (
            {"muscles": {"SF": (0.004, 0.1)}, "rtol": 1e-6, "gradient": True},
            ["--muscle", "SF=0.004:0.1", "--rtol", "1e-6", "--gradient"],
        ),
        (
            {"rtol": 1e-6, "wrt": ["muscles.SE.mmax_nm", "muscles.EE.sexm_deg"]},
            ["--rtol", "1e-6", "--wrt", "muscles.SE.mmax_nm", "--wrt", "muscles.EE.sexm_deg"],
        ),
    ],
)
def test_arguments_are_the_commands(cli, kwargs, flags):
    assert throwsim.Arm().throw(**kwargs).to_dict() == cli_json(cli, *flags)


def test_a_spec_file_is_named_as_the_command_names_it(cli):
    t = throwsim.Arm("model-spec/arm.ron").throw(muscles={"WF": 0.3})
    assert t.spec == "model-spec/arm.ron"
    assert t.to_dict() == cli_json(cli, "--spec", "model-spec/arm.ron", "--muscle", "WF=0.3")


def test_the_trajectory_is_the_motion_the_json_reports_at_release():
    arm = throwsim.Arm()
    t = arm.throw(per_interval=5)
    tr = t.trajectory
    n = len(tr)
    assert n == 3001  # 0.6 s, 5 samples per ms
    assert tr.joint_angle_rad.shape == tr.joint_velocity_rad_s.shape == (n, 3)
    assert tr.muscle_torque_nm.shape == tr.activation.shape == (n, 6)
    assert tr.ball_position_m.shape == tr.ball_velocity_m_s.shape == (n, 2)
    assert tr.joints == arm.joints == t.joints
    assert tr.muscles == arm.muscles == t.muscles
    k = tr.release_sample
    assert tr.time_s[k] == t.release_time_s
    assert tr.joint_angle_rad[k].tolist() == t.joint_angles_rad
    assert tr.joint_velocity_rad_s[k].tolist() == t.joint_velocities_rad_s
    assert tr.ball_position_m[k].tolist() == t.release_position_m
    assert tr.ball_velocity_m_s[k].tolist() == t.release_velocity_m_s
    assert np.hypot(*tr.ball_velocity_m_s[k]) == pytest.approx(t.release_speed_m_s, rel=1e-15)
    # The peak torques up to release, on the 1 ms grid the judge samples.
    grid = np.abs(tr.muscle_torque_nm[: k + 1 : 5])
    assert grid.max(axis=0) == pytest.approx(t.peak_torque_nm, rel=1e-12)
    assert ((tr.activation >= 0) & (tr.activation <= 1)).all()
    # The named arrays are columns of the table of every analysis.
    c = tr.columns.index
    assert (tr.table[:, c("t_s")] == tr.time_s).all()
    assert (tr.table[:, c("elbow_angle_rad")] == tr.joint_angle_rad[:, 1]).all()
    assert (tr.table[:, c("WF_activation")] == tr.activation[:, 4]).all()
    assert (tr.table[:, c("ball_vy_m_s")] == tr.ball_velocity_m_s[:, 1]).all()


def test_to_pandas_is_the_commands_trajectory_csv(cli, tmp_path):
    pandas = need("pandas")
    run(cli, "throw", "--out", tmp_path / "optimal")
    csv = throwsim._read_csv(tmp_path / "optimal" / "trajectory.csv")
    df = throwsim.Arm().throw().to_pandas()
    assert list(df.columns) == list(csv.columns)
    # trajectory.csv keeps every 1 ms, the 10th sample; the numbers exactly.
    every_ms = df.iloc[::10].reset_index(drop=True)
    assert every_ms.shape == csv.shape
    assert (every_ms.to_numpy() == csv.to_numpy()).all()
