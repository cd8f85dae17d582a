"""Bad input raises ValueError with the command's message (its exit code 2), a failure
inside RuntimeError with its message (exit code 1): the same cases through the command
and through Python."""

import os

import pytest

import throwsim
from conftest import cli_error

FOUR = """Experiment(
    name: "four",
    grid: [List(var: "SE.on_s", values: [0.1, 0.2, 0.3, 0.4])],
)
"""

SHORT1 = "experiments/chapter3/SHORT1.ron"


def raised(kind, f) -> str:
    with pytest.raises(kind) as e:
        f()
    return str(e.value)


@pytest.mark.parametrize(
    "call, flags",
    [
        (lambda a: a.throw(muscles={"XX": 0.1}), ["--muscle", "XX=0.1"]),
        (lambda a: a.throw(muscles={"SE": 5}), ["--muscle", "SE=5"]),
        (lambda a: a.throw(muscles={"SF": (0.2, 0.1)}), ["--muscle", "SF=0.2:0.1"]),
        (lambda a: a.throw(muscles=["SE"]), ["--muscle", "SE"]),
        (lambda a: a.throw(muscles=["SE=soon"]), ["--muscle", "SE=soon"]),
        (lambda a: a.throw(set={"muscles.SE.mmax_nm": -1}), ["--set", "muscles.SE.mmax_nm=-1"]),
        (lambda a: a.throw(set={"muscles.XX.mmax_nm": 1}), ["--set", "muscles.XX.mmax_nm=1"]),
        (lambda a: a.throw(set=["gravity_m_s2"]), ["--set", "gravity_m_s2"]),
        (
            lambda a: a.throw(muscles={"SE": 5}, set={"muscles.SE.mmax_nm": -1}),
            ["--muscle", "SE=5", "--set", "muscles.SE.mmax_nm=-1"],
        ),
        (lambda a: a.throw(method="euler"), ["--method", "euler"]),
        (lambda a: a.throw(rtol=1), ["--rtol", "1"]),
        (lambda a: a.throw(method="ros3p", rtol=1e-12), ["--method", "ros3p", "--rtol", "1e-12"]),
    ],
)
def test_a_throws_bad_input_has_the_commands_message(cli, call, flags):
    message = raised(ValueError, lambda: call(throwsim.Arm()))
    assert message == cli_error(cli, "throw", *flags)


def test_a_spec_that_cannot_be_read(cli):
    message = raised(ValueError, lambda: throwsim.Arm("no/such/arm.ron"))
    assert message == cli_error(cli, "throw", "--spec", "no/such/arm.ron")


def test_a_spec_of_another_structure_says_how_to_rebuild(cli):
    spec = "tests/fixtures/two_segment.ron"
    message = raised(ValueError, lambda: throwsim.Arm(spec))
    command = cli_error(cli, "throw", "--spec", spec)
    assert "structure differs" in command
    assert message.startswith(command + "\n")
    assert "THROWSIM_SPEC=<path to the spec> pip install ." in message


def test_pythons_own_arguments():
    arm = throwsim.Arm()
    assert raised(ValueError, lambda: arm.throw(per_interval=0)).startswith(
        "per_interval=0: must be from 1 to 1000"
    )
    assert raised(ValueError, lambda: arm.throw(muscles={"SE": "soon"})).startswith(
        "muscles['SE']: 'soon' is not a time in s"
    )
    assert raised(ValueError, lambda: arm.batch(["SE.on_s"], [[0.1, 0.2]])) == (
        "values has 2 columns, and 1 columns are named"
    )
    assert raised(ValueError, lambda: arm.batch(["SE.on_s"], [[[0.1]]])).startswith(
        "values: expected (rows, 1) numbers"
    )
    assert raised(ValueError, lambda: arm.batch(["SE.on_s"], [[0.1]], threads=5000)).startswith(
        "threads=5000: at most 1024 threads"
    )


def test_a_batchs_bad_columns_and_values():
    arm = throwsim.Arm()
    assert raised(ValueError, lambda: arm.batch(["XX.on_s"], [[0.1]])) == (
        'experiment "Arm.batch": grid variable XX.on_s: no muscle named "XX"'
    )
    assert raised(ValueError, lambda: arm.batch(["SE.on_s", "SE[0].on_s"], [[0.1, 0.2]])) == (
        'experiment "Arm.batch": grid variables SE.on_s and SE[0].on_s both change the onset '
        "of SE's activation 0: a grid varies each quantity on one axis"
    )
    assert "must be finite" in raised(ValueError, lambda: arm.batch(["SE.on_s"], [[float("nan")]]))
    assert raised(ValueError, lambda: arm.batch(["SE.on_s"], [[0.1]], rtol=1)) == (
        "--rtol 1: must be in [1e-12, 1e-2] for Rodas5P (the absolute tolerance is rtol/100)"
    )
    assert raised(ValueError, lambda: arm.batch(["SE.on_s"], [[0.1]], method="rk4")).startswith(
        "--method rk4: unknown method"
    )


def test_an_experiments_bad_input_has_the_commands_message(cli, tmp_path):
    four = tmp_path / "four.ron"
    four.write_text(FOUR)
    cases = [
        (lambda: throwsim.run_experiment("no/such.ron"), ["batch", "no/such.ron"]),
        (lambda: throwsim.run_experiment(SHORT1, shard="3/2"), ["batch", SHORT1, "--shard", "3/2"]),
        (lambda: throwsim.run_experiment(SHORT1, out="-"), ["batch", SHORT1, "--out", "-"]),
        (
            lambda: throwsim.merge(four, [tmp_path / "none.csv"], tmp_path / "m.csv"),
            ["merge", four, tmp_path / "none.csv", "--out", tmp_path / "m.csv"],
        ),
    ]
    for call, args in cases:
        assert raised(ValueError, call) == cli_error(cli, *args)
    assert raised(ValueError, lambda: throwsim.run_experiment(SHORT1, shard=(0, 2))) == (
        "--shard 0/2: expected K/N with 1 <= K <= N"
    )


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_a_write_failing_mid_run_is_a_runtime_error(cli, tmp_path):
    four = tmp_path / "four.ron"
    four.write_text(FOUR)
    # The batch's record goes to a full device: the output was opened, then the write
    # failed (the command's exit code 1).
    for name in ("py.csv", "cmd.csv"):
        os.symlink("/dev/full", tmp_path / f"{name}.meta.json")
    message = raised(RuntimeError, lambda: throwsim.run_experiment(four, out=tmp_path / "py.csv"))
    command = cli_error(cli, "batch", four, "--quiet", "--out", tmp_path / "cmd.csv", code=1)
    assert message == command.replace("cmd.csv", "py.csv")
    assert message.endswith("No space left on device (os error 28)")


def test_a_forced_instruction_set_level_that_is_not_one_fails_the_import():
    import subprocess
    import sys

    env = dict(os.environ, THROWSIM_ISA="avx1024")
    p = subprocess.run(
        [sys.executable, "-c", "import throwsim"], env=env, capture_output=True, text=True
    )
    assert p.returncode != 0
    assert (
        'ValueError: THROWSIM_ISA="avx1024" is not an instruction-set level: '
        "expected one of baseline, avx2, avx512" in p.stderr
    )
    env["THROWSIM_ISA"] = "baseline"
    p = subprocess.run(
        [sys.executable, "-c", "import throwsim; print(throwsim.ISA)"],
        env=env,
        capture_output=True,
        text=True,
    )
    assert p.stdout.strip() == "baseline", p.stderr
