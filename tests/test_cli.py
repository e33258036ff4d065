"""The console script: the demo runs and writes its outputs; every flag has help; bad arguments
exit 2, one line."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest
from cli_run import run_cli

from ec2c_gym.cli import build_parser, main
from ec2c_gym.envs.registry import PLUG_CLEAR, REGISTRY, WIPE
from ec2c_gym.teleop.devices import ScriptedDevice
from ec2c_gym.teleop.live import MAX_SPEED_M_S, MAX_TURN_RAD_S, LiveOperator

ROOT = Path(__file__).parents[1]


#: Refusals that import the rl extra's stable-baselines3 (and torch) first: seconds each.
RL_REFUSALS = [
    ("rl", "--env", WIPE, "--algo", "ppo", "--demos", "2", "--out", "x"),
    ("rl", "--env", "EC2C-Nope-v7", "--algo", "ppo", "--out", "x"),
    ("rl", "--env", WIPE, "--algo", "ppo", "--reward-weights", "fly=1", "--out", "x"),
]


@pytest.mark.parametrize(
    "args",
    [
        ("demo", "--episodes", "0"),
        ("demo", "--episodes", "many"),
        ("demo", "--bogus"),
        ("nonsense",),
        (),
        ("rl", "--env", WIPE, "--algo", "dqn", "--out", "x"),
        ("rl", "--env", WIPE, "--algo", "ppo", "--reward-weights", "press", "--out", "x"),
        *(pytest.param(args, marks=pytest.mark.slow) for args in RL_REFUSALS),
        ("reproduce", "table9"),
        ("reproduce", "main_results", "--seeds", "0"),
        ("reproduce", "main_results", "--policy", "pi0"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(args):
    proc = run_cli(*args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0]


@pytest.mark.slow
def test_demo_reports_every_env_and_writes_plot_and_video(tmp_path):
    proc = run_cli("demo", "--episodes", "1", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    for stem in ("plugclear-v8", "plugblind-v8"):
        assert (tmp_path / f"{stem}.png").stat().st_size > 1000
        assert (tmp_path / f"{stem}.gif").stat().st_size > 1000
    assert PLUG_CLEAR in proc.stdout and "success 1/1" in proc.stdout
    # One column of plots per arm: the bimanual Microwave's figure is twice as wide.
    import imageio.v3 as iio

    single, double = (iio.imread(tmp_path / f"{s}-v7.png").shape[1] for s in ("toss", "microwave"))
    assert double == 2 * single
    # The README shows what the demo prints: the same lines for the same ids, in order.
    shown = README_DEMO.search((ROOT / "README.md").read_text())
    assert shown, "README.md shows no demo output"
    printed = [line.split()[0] for line in proc.stdout.splitlines() if " success " in line]
    assert [line.split()[0] for line in shown[1].splitlines() if " success " in line] == printed


#: The demo's output as the README shows it (the block after "It prints").
README_DEMO = re.compile(r"It prints.*?\n```\n(.*?)```", re.DOTALL)


def test_demo_names_a_camera_some_task_lacks_in_one_line(tmp_path):
    proc = run_cli("demo", "--episodes", "1", "--out", str(tmp_path), "--camera", "nope")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "no camera named 'nope'" in lines[0]


def _parsers(parser: argparse.ArgumentParser):
    """``parser`` and every subparser below it."""
    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                yield from _parsers(sub)


def test_every_action_of_every_command_has_help():
    missing = []
    for parser in _parsers(build_parser()):
        parser.format_help()  # a stray % in a help text raises here
        for action in parser._actions:
            pseudo = getattr(action, "_choices_actions", [])  # the commands' own lines
            for a in [action, *pseudo]:
                if not isinstance(a, argparse._HelpAction) and a.help in (
                    None,
                    "",
                    argparse.SUPPRESS,
                ):
                    missing.append(f"{parser.prog} {'/'.join(a.option_strings) or a.dest}")
    assert not missing, f"actions without help: {missing}"


#: Every seed flag of the command line, by command (reproduce's --seeds counts, it seeds nothing).
SEED_FLAGS = [
    ("record", "--seed"),
    ("train", "--seed"),
    ("eval", "--seed-start"),
    ("dagger", "--seed-start"),
    ("rl", "--seed"),
    ("teleop", "--seed"),
]


def test_seed_flags_lists_every_seed_flag_of_the_parser():
    found = {
        (parser.prog.split()[-1], flag)
        for parser in _parsers(build_parser())
        for action in parser._actions
        for flag in action.option_strings
        if flag == "--seed" or flag.startswith("--seed-")
    }
    assert found == set(SEED_FLAGS)


def _refusal(capsys, *argv: str) -> str:
    """The one stderr line of a command line the parser refuses with exit code 2."""
    with pytest.raises(SystemExit) as exit_:
        main(list(argv))
    assert exit_.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


@pytest.mark.parametrize(("command", "flag"), SEED_FLAGS)
@pytest.mark.parametrize("value", ["-1", "1.5"])
def test_a_seed_that_is_not_a_non_negative_integer_exits_2_naming_the_flag(
    capsys, command, flag, value
):
    line = _refusal(capsys, command, flag, value)
    assert f"argument {flag}:" in line and "non-negative integer" in line and value in line


TELEOP = ("teleop", "--env", next(iter(REGISTRY)), "--device", "keyboard")
RATES = [("--speed", "speed", MAX_SPEED_M_S), ("--turn", "turn", MAX_TURN_RAD_S)]


@pytest.mark.parametrize(("flag", "name", "top"), RATES)
@pytest.mark.parametrize("value", ["0", "-0.1", "over", "nan", "inf", "fast"])
def test_teleop_refuses_a_speed_out_of_range_in_one_line_naming_the_flag(
    capsys, flag, name, top, value
):
    text = str(2 * top) if value == "over" else value
    line = _refusal(capsys, *TELEOP, flag, text)
    assert line.startswith("ec2c-gym teleop: error:") and f"argument {flag}:" in line


@pytest.mark.parametrize(("flag", "name", "top"), RATES)
@pytest.mark.parametrize("fraction", [0.01, 0.5, 1.0, 1.01])
def test_teleop_takes_the_speeds_the_live_operator_takes(flag, name, top, fraction):
    value = top * fraction
    try:
        LiveOperator(ScriptedDevice([{"t": 0}]), **{name: value})
    except ValueError:
        with pytest.raises(SystemExit):
            build_parser().parse_args([*TELEOP, flag, str(value)])
        assert fraction > 1
    else:
        assert getattr(build_parser().parse_args([*TELEOP, flag, str(value)]), name) == value


#: ``rl`` keyword refusals, each before the rl extra is imported or anything is written.
RL_ENV_KWARGS_REFUSALS = [
    (("--env-kwargs", "{contact_variation: 0}"), "not JSON"),
    (("--env-kwargs", "[1, 2]"), "JSON object"),
    (("--env-kwargs", '{"friction": 1}'), "takes no ['friction']"),
    (("--env-kwargs", '{"contact_variation": -1}'), "contact_variation must be in"),
    (("--env-kwargs", '{"sparse_reward": "yes"}'), "sparse_reward must be a bool"),
    (("--env-kwargs", '{"obs_mode": "C"}'), "--io for obs_mode"),
    (("--sparse-reward", "--env-kwargs", '{"sparse_reward": true}'), "their own flags"),
    (("--io", "E2E"), "invalid choice: 'E2E'"),
]


@pytest.mark.parametrize(("extra", "words"), RL_ENV_KWARGS_REFUSALS)
def test_rl_refuses_bad_env_kwargs_or_io_in_one_line_writing_nothing(
    capsys, tmp_path, extra, words
):
    out = tmp_path / "run"
    line = _refusal(capsys, "rl", "--env", WIPE, "--algo", "ppo", *extra, "--out", str(out))
    assert "error:" in line and words in line, line
    assert not out.exists()


@pytest.mark.parametrize(("io", "obs_mode"), [("C2C", "C"), ("E2C", "E"), (None, None)])
def test_rl_passes_the_io_s_obs_mode_and_the_env_kwargs_to_train_rl(
    monkeypatch, tmp_path, io, obs_mode
):
    pytest.importorskip("stable_baselines3")
    import ec2c_gym.rl.train as rl_train

    calls = []

    def fake(env_id, algo, out, **kwargs):
        calls.append((env_id, algo, kwargs))
        return rl_train.RLResult(Path(out), 0, 0.0, {"success_rate": 0.0})

    monkeypatch.setattr(rl_train, "train_rl", fake)
    chosen = ("--io", io) if io else ()
    argv = ["rl", "--env", WIPE, "--algo", "sac", *chosen, "--sparse-reward"]
    assert main([*argv, "--env-kwargs", '{"contact_variation": 0}', "--out", "x"]) == 0
    [(env_id, algo, kwargs)] = calls
    expected = {"contact_variation": 0, "sparse_reward": True}
    if obs_mode:
        expected["obs_mode"] = obs_mode
    assert (env_id, algo, kwargs["env_kwargs"]) == (WIPE, "sac", expected)


def test_a_message_of_several_lines_is_refused_in_one(capsys):
    with pytest.raises(SystemExit) as exit_:
        build_parser().error("no display:\n  * set DISPLAY\n")
    assert exit_.value.code == 2
    assert capsys.readouterr().err == "ec2c-gym: error: no display: * set DISPLAY\n"
