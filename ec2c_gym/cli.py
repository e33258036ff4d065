"""``ec2c-gym`` command line: ``demo``, ``record``, ``train``, ``eval``, ``dagger``, ``rl``,
``reproduce``, ``teleop``."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

import gymnasium as gym

from ec2c_gym.chunking.report import EVAL_SEED_START
from ec2c_gym.chunking.runner import MODES
from ec2c_gym.cluster import LOCAL
from ec2c_gym.datasets.record import RecordError, record
from ec2c_gym.datasets.record_live import record_teleop, teleop_episodes
from ec2c_gym.datasets.training_view import IO_NAMES, OBS_INPUTS, OBS_MODES
from ec2c_gym.envs.memory import MAX_FRAMES, MAX_STRIDE, MEMORY_OF
from ec2c_gym.envs.registry import REGISTRY, entry
from ec2c_gym.operators.demo import run_demo
from ec2c_gym.robot.checks import check_int, check_positive, check_range
from ec2c_gym.studies.ceilings import CeilingsError, ceilings
from ec2c_gym.studies.reproduce import STUDIES, ReproduceError, reproduce
from ec2c_gym.studies.sweeps import SWEEPS
from ec2c_gym.studies.tables import RECIPE, TABLES
from ec2c_gym.teleop.devices import DEVICES, make_device
from ec2c_gym.teleop.live import MAX_SPEED_M_S, MAX_TURN_RAD_S, LiveOperator
from ec2c_gym.torch_device import TORCH_DEVICES

#: The chunk policies ``train`` and ``reproduce`` build.
POLICIES = ("mlp", "act", "diffusion", "flow")
#: The I/Os an RL policy can have: its action is always a command C, never an E2E target.
RL_IO_NAMES = tuple(io for io in IO_NAMES if io.endswith("2C"))


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        # One line and exit code 2, as every bad-input path of the project does, even where a
        # library's message holds several (pynput's without a display).
        line = " ".join(part.strip() for part in message.splitlines() if part.strip())
        sys.stderr.write(f"{self.prog}: error: {line}\n")
        raise SystemExit(2)


def _device_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--device",
        default="auto",
        choices=TORCH_DEVICES,
        help="where torch runs (auto: cuda where torch sees a GPU, else cpu; default: auto)",
    )


def _int_in(low: int, high: int | None = None) -> Callable[[str], int]:
    """An argparse type: an integer in [low, high], by ``check_int``'s rule and in its words."""

    def parse(text: str) -> int:
        try:
            value: object = int(text)
        except ValueError:
            value = text  # check_int refuses it in the same words as a number out of range
        return check_int("value", value, low, high, error=argparse.ArgumentTypeError)

    return parse


def _number(check: Callable[[str, float], float]) -> Callable[[str], float]:
    """An argparse type: a number that ``check(name, value)``, a project validator, accepts."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"value must be a number, got {text!r}") from None
        try:
            return check("value", value)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return parse


_positive_int = _int_in(1)
_non_negative_int = _int_in(0)
#: Every seed flag's type (numpy's seeding refuses negative seeds).
_seed = _non_negative_int
_seconds = _number(lambda name, value: check_range(name, value, 0.0, math.inf, "s"))
_speed = _number(lambda name, value: check_positive(name, value, MAX_SPEED_M_S, "m/s"))
_turn = _number(lambda name, value: check_positive(name, value, MAX_TURN_RAD_S, "rad/s"))
#: DAgger's beta: the expert's share of round i is beta^i.
_beta = _number(lambda name, value: check_range(name, value, 0.0, 1.0))


def build_parser() -> _Parser:
    """The ``ec2c-gym`` parser, one subparser a command."""
    parser = _Parser(prog="ec2c-gym", description=__doc__)
    sub = parser.add_subparsers(
        dest="command", required=True, parser_class=_Parser, help="the command to run"
    )
    commands = (
        _add_demo,
        _add_record,
        _add_train,
        _add_eval,
        _add_dagger,
        _add_rl,
        _add_reproduce,
        _add_teleop,
    )
    for add in commands:
        add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    run = {
        "demo": _demo,
        "record": _record,
        "train": _train,
        "eval": _eval,
        "dagger": _dagger,
        "rl": _rl,
        "reproduce": _reproduce,
        "teleop": _teleop,
    }[args.command]
    return run(parser, args)


def _env_arg(parser: Any, note: str = "", **kwargs: Any) -> None:
    parser.add_argument("--env", help=f"task id, one of {', '.join(REGISTRY)}{note}", **kwargs)


def _add_demo(sub: Any) -> None:
    demo = sub.add_parser("demo", help="roll out every env with its scripted operator")
    demo.add_argument(
        "--episodes", type=_positive_int, default=5, help="episodes per env (default: %(default)s)"
    )
    demo.add_argument(
        "--out", type=Path, default=Path("demo_out"), help="output folder (default: %(default)s)"
    )
    demo.add_argument("--no-video", action="store_true", help="skip the GIFs (no rendering)")
    demo.add_argument(
        "--camera", default=None, help="the videos' camera (default: each task's overview)"
    )


def _demo(parser: _Parser, args: argparse.Namespace) -> int:
    try:
        run_demo(args.out, episodes=args.episodes, video=not args.no_video, camera=args.camera)
    except ValueError as exc:  # a camera some task lacks
        parser.error(str(exc))
    return 0


def _add_record(sub: Any) -> None:
    rec = sub.add_parser(
        "record",
        help="record the task's scripted operator (under the human model) into a LeRobot "
        "dataset (needs ec2c-gym[lerobot])",
    )
    _env_arg(rec, required=True)
    rec.add_argument(
        "--episodes",
        type=_positive_int,
        required=True,
        help="successful episodes to keep (every one tried with --keep-failures)",
    )
    rec.add_argument("--out", type=Path, required=True, help="dataset folder (must not exist)")
    rec.add_argument(
        "--workers",
        type=_positive_int,
        default=1,
        help="simulation processes (default: %(default)s)",
    )
    rec.add_argument(
        "--num-envs",
        type=_positive_int,
        default=1,
        help="episodes simulated at once on the vector env, in this process (default: %(default)s)",
    )
    rec.add_argument("--keep-failures", action="store_true", help="keep failed episodes too")
    rec.add_argument(
        "--cameras", default="", help="comma-separated cameras to record as video (wrist,head)"
    )
    rec.add_argument(
        "--image-size",
        type=_positive_int,
        nargs=2,
        default=(96, 96),
        metavar=("H", "W"),
        help="camera image height and width, pixels (default: %(default)s)",
    )
    rec.add_argument(
        "--camera-fps",
        type=_positive_int,
        default=20,
        help="camera frames per second, a divisor of 60 (default %(default)s: the model rate)",
    )
    rec.add_argument(
        "--seed",
        type=_seed,
        default=0,
        help="the first episode's seed, counting up (default: %(default)s)",
    )
    rec.add_argument(
        "--no-human-model", action="store_true", help="bare scripted operator (no human model)"
    )
    rec.add_argument(
        "--expert",
        action="store_true",
        help="demonstrate with the observation-only expert (DAgger's planner, chunked, sync, "
        "zero latency) instead of the scripted operator; no human model",
    )
    rec.add_argument("--resume", action="store_true", help="continue an interrupted recording")
    rec.add_argument(
        "--part-size",
        type=_positive_int,
        default=25,
        help="episodes per checkpoint (default: %(default)s)",
    )
    _add_ray(rec)


def _add_ray(parser: Any) -> None:
    parser.add_argument(
        "--ray",
        nargs="?",
        const=LOCAL,
        default=None,
        metavar="ADDRESS",
        help="run on Ray: a local runtime, or the cluster at ADDRESS (needs ec2c-gym[ray])",
    )


def _interrupted(out: Path) -> int:
    """A run stopped with Ctrl-C: how to continue it, and the shell's exit code for SIGINT."""
    sys.stderr.write(f"ec2c-gym: interrupted; continue with --resume --out {out}\n")
    return 130


def _record(parser: _Parser, args: argparse.Namespace) -> int:
    cameras = tuple(c.strip() for c in args.cameras.split(",") if c.strip())
    try:
        summary = record(
            args.env,
            args.episodes,
            args.out,
            workers=args.workers,
            num_envs=args.num_envs,
            keep_failures=args.keep_failures,
            cameras=cameras,
            image_size=tuple(args.image_size),
            camera_fps=args.camera_fps,
            seed=args.seed,
            human_model=not args.no_human_model,
            expert=args.expert,
            resume=args.resume,
            part_size=args.part_size,
            ray=args.ray,
        )
    except RecordError as exc:
        parser.error(f"record: {exc}")
    except KeyboardInterrupt:
        return _interrupted(args.out)
    if summary.new_episodes == 0:
        print(f"{summary.out}: already holds {summary.episodes} episodes; nothing to do")
    else:
        print(
            f"{summary.out}: {summary.episodes} episodes ({summary.new_episodes} new, "
            f"{summary.successes}/{summary.tried} simulated successful, "
            f"{summary.episodes_per_minute:.1f} episodes/min)"
        )
    return 0


def _add_obs(parser: argparse.ArgumentParser, help: str) -> None:
    parser.add_argument(
        "--obs", default="state", choices=OBS_INPUTS, help=f"{help} (default: %(default)s)"
    )


def _add_train(sub: Any) -> None:
    tr = sub.add_parser(
        "train", help="train a chunk policy on a recording (needs ec2c-gym[lerobot])"
    )
    tr.add_argument("--dataset", type=Path, required=True, help="a recorded dataset folder")
    _device_arg(tr)
    tr.add_argument("--io", required=True, choices=IO_NAMES, help="the policy's I/O")
    tr.add_argument(
        "--policy", default=None, choices=POLICIES, help="policy family (default: the recipe's)"
    )
    tr.add_argument(
        "--obs-history",
        type=_positive_int,
        default=None,
        help="T_obs, in 20 Hz model steps (default: the recipe's)",
    )
    tr.add_argument(
        "--memory",
        type=_int_in(0, MAX_FRAMES),
        default=None,
        help="earlier frames of the I/O's state and the task state the policy reads besides "
        "T_obs (0: none; needs --obs state; default: the recipe's)",
    )
    tr.add_argument(
        "--memory-stride",
        type=_int_in(1, MAX_STRIDE),
        default=15,
        help="control ticks between the memory's frames (60 Hz; default: %(default)s, 0.25 s)",
    )
    tr.add_argument(
        "--memory-of",
        default=None,
        choices=MEMORY_OF,
        help="what a memory frame holds: all (the I/O's state and the task state) or task (the "
        "task state alone; default: the recipe's)",
    )
    tr.add_argument(
        "--kept",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="the policy also reads what the task's observer keeps from earlier frames "
        "(PlugBlind: the holes last seen clear; needs --obs state; default: the recipe's)",
    )
    tr.add_argument(
        "--inpaint",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="train with the committed prefix (default: the recipe's)",
    )
    tr.add_argument("--row-stats", action="store_true", help="action statistics per chunk row")
    tr.add_argument(
        "--shared-pose-stats",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="EC2C: E and C normalised by their pooled statistics, or each by its own "
        "(default: pooled)",
    )
    _add_obs(tr, "beside the state: the task state, or the recording's cameras")
    tr.add_argument(
        "--vision-backbone",
        default="conv",
        choices=("conv", "resnet18"),
        help="camera encoder (default: %(default)s)",
    )
    tr.add_argument(
        "--aux-state",
        type=float,
        default=0.0,
        metavar="WEIGHT",
        help="camera MLPs: weight of an auxiliary loss training the camera features to predict "
        "the task state too (training only; default: %(default)s, none)",
    )
    tr.add_argument(
        "--steps", type=_positive_int, default=None, help="training steps (default: per policy)"
    )
    tr.add_argument(
        "--batch", type=_positive_int, default=64, help="batch size (default: %(default)s)"
    )
    tr.add_argument("--seed", type=_seed, default=0, help="training seed (default: %(default)s)")
    tr.add_argument(
        "--threads", type=_positive_int, default=1, help="torch threads (default: %(default)s)"
    )
    tr.add_argument(
        "--eval-every",
        type=_positive_int,
        help="validation period, training steps (default: 250; flow: 1000)",
    )
    tr.add_argument("--resume", action="store_true", help="continue the run in --out")
    tr.add_argument("--out", type=Path, required=True, help="output folder")


def _add_eval(sub: Any) -> None:
    ev = sub.add_parser("eval", help="evaluate a trained policy on held-out seeds")
    ev.add_argument("--policy", type=Path, required=True, help="a checkpoint folder")
    _device_arg(ev)
    _env_arg(ev, " (default: the policy's training env)", default=None)
    ev.add_argument(
        "--episodes", type=_positive_int, default=50, help="episodes (default: %(default)s)"
    )
    ev.add_argument(
        "--mode",
        default=None,
        choices=MODES,
        help="chunk executor mode (default: inpaint for a policy trained with --inpaint, else "
        "sync)",
    )
    ev.add_argument(
        "--latency",
        type=_seconds,
        default=0.1,
        help="simulated inference latency, seconds >= 0 (default: %(default)s)",
    )
    ev.add_argument(
        "--seed-start",
        type=_seed,
        default=EVAL_SEED_START,
        help="the first held-out seed, counting up (default: %(default)s)",
    )
    ev.add_argument("--start-stage", default=None, help="start where the operator begins it")
    ev.add_argument(
        "--video",
        type=_non_negative_int,
        default=0,
        help="GIFs of the first N (default: %(default)s)",
    )
    ev.add_argument(
        "--num-envs",
        type=_int_in(1, 256),
        default=1,
        help="episodes simulated at once on the vector env, one batched policy call a tick "
        "(default: %(default)s)",
    )
    ev.add_argument(
        "--render",
        action="store_true",
        help="watch the episodes live in MuJoCo's viewer, in real time (needs a display)",
    )
    ev.add_argument(
        "--threads", type=_positive_int, default=1, help="torch threads (default: %(default)s)"
    )
    ev.add_argument("--out", type=Path, default=None, help="folder for eval.json / eval.md")
    _add_ray(ev)


def _add_dagger(sub: Any) -> None:
    dg = sub.add_parser(
        "dagger",
        help="DAgger: roll a trained run out, label it with the observation-only expert, "
        "retrain on the aggregate (needs ec2c-gym[lerobot])",
    )
    dg.add_argument("--policy", type=Path, required=True, help="a training run (ec2c-gym train)")
    _device_arg(dg)
    dg.add_argument(
        "--out", type=Path, required=True, help="output folder: the aggregate and a run"
    )
    dg.add_argument("--rounds", type=_positive_int, default=3, help="rounds (default: %(default)s)")
    dg.add_argument(
        "--episodes",
        type=_positive_int,
        default=20,
        help="rollouts a round (default: %(default)s)",
    )
    dg.add_argument(
        "--beta",
        type=_beta,
        default=0.5,
        help="the expert's share decays as beta^round, beta in [0, 1] (default: %(default)s)",
    )
    dg.add_argument(
        "--steps",
        type=_positive_int,
        default=None,
        help="training steps a round (default: the run's own)",
    )
    dg.add_argument(
        "--seed-start",
        type=_seed,
        default=None,
        help="the first rollout seed, counting up, below the evaluation seeds "
        "(default: above the demonstrations')",
    )
    dg.add_argument(
        "--mode",
        default=None,
        choices=tuple(m for m in MODES if m != "temporal_ensemble"),
        help="chunk executor mode (default: inpaint for a policy trained with --inpaint, else "
        "sync)",
    )
    dg.add_argument(
        "--latency",
        type=_seconds,
        default=0.1,
        help="simulated inference latency, seconds >= 0 (default: %(default)s)",
    )
    dg.add_argument("--resume", action="store_true", help="continue the run in --out")
    _add_ray(dg)


def _dagger(parser: _Parser, args: argparse.Namespace) -> int:
    from ec2c_gym.policies.dagger import DaggerError, dagger

    try:
        result = dagger(
            args.policy,
            args.out,
            rounds=args.rounds,
            episodes=args.episodes,
            beta=args.beta,
            steps=args.steps,
            seed_start=args.seed_start,
            mode=args.mode,
            latency=args.latency,
            resume=args.resume,
            ray=args.ray,
            device=args.device,
        )
    except DaggerError as exc:
        parser.error(f"dagger: {exc}")
    except KeyboardInterrupt:
        return _interrupted(args.out)
    print(result.markdown, end="")
    return 0


def _add_rl(sub: Any) -> None:
    rl = sub.add_parser("rl", help="train PPO or SAC on the vector env (needs ec2c-gym[rl])")
    _env_arg(rl, required=True)
    rl.add_argument("--algo", required=True, choices=("ppo", "sac"), help="the RL algorithm")
    _device_arg(rl)
    steps = {
        "--steps": (200_000, "environment steps in all"),
        "--eval-every": (20_000, "environment steps between held-out evaluations"),
        "--checkpoint-every": (20_000, "environment steps between checkpoints"),
        "--n-envs": (16, "parallel environments"),
        "--eval-episodes": (20, "held-out episodes an evaluation"),
    }
    for flag, (default, what) in steps.items():
        rl.add_argument(
            flag, type=_positive_int, default=default, help=f"{what} (default: %(default)s)"
        )
    rl.add_argument("--seed", type=_seed, default=0, help="training seed (default: %(default)s)")
    rl.add_argument(
        "--max-episode-steps",
        type=_positive_int,
        default=None,
        help="time limit, 60 Hz control ticks (default: the task's)",
    )
    rl.add_argument(
        "--reward-weights", type=_weights, default=None, help="override weights: reach=2,grasp=1"
    )
    rl.add_argument("--sparse-reward", action="store_true", help="reward success only")
    rl.add_argument(
        "--io",
        choices=RL_IO_NAMES,
        default=None,
        help="the observation the policy reads: E2C the execution E (obs_mode E), EC2C E and "
        "the command C (EC), C2C C alone (C); no E2E, the action is always a command "
        "(default: EC2C, the env's own obs_mode)",
    )
    rl.add_argument(
        "--env-kwargs",
        type=_json_object,
        default={},
        metavar="JSON",
        help='gym.make keywords, a JSON object: {"contact_variation": 0}',
    )
    rl.add_argument(
        "--demos",
        type=_non_negative_int,
        default=0,
        help="SAC: operator episodes in the buffer (default: %(default)s)",
    )
    rl.add_argument("--resume", action="store_true", help="continue the run in --out")
    rl.add_argument("--out", type=Path, required=True, help="output folder")


def _json_object(text: str) -> dict[str, Any]:
    """An argparse type: a JSON object (its keys checked against an env by
    :func:`_env_kwargs`)."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"not JSON ({exc}): {text!r}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object of keywords, got {text!r}")
    return value


def _env_kwargs(parser: _Parser, env_id: str, kwargs: dict[str, Any]) -> dict[str, Any]:
    """``kwargs`` if ``env_id`` takes every one of them with its value (the env is made once
    to check), else exit 2 naming the problem."""
    try:
        known = entry(env_id).keyword_defaults()
    except ValueError as exc:
        parser.error(str(exc))
    unknown = sorted(set(kwargs) - set(known))
    if unknown:
        parser.error(f"--env-kwargs: {env_id} takes no {unknown}; it takes {sorted(known)}")
    try:
        gym.make(env_id, **kwargs).close()
    except (ValueError, TypeError, gym.error.Error) as exc:
        parser.error(f"--env-kwargs: {exc}")
    return kwargs


def _add_reproduce(sub: Any) -> None:
    rp = sub.add_parser(
        "reproduce", help="record, train and evaluate one of the paper's tables (ec2c-gym[lerobot])"
    )
    _device_arg(rp)
    rp.add_argument(
        "table",
        choices=(*STUDIES, "all", "sweeps", "ceilings"),
        help="a paper table's label or a sweep; all: the paper's tables; sweeps: every sweep; "
        "ceilings: the scripted operators from the true state and from the observation",
    )
    rp.add_argument(
        "--out",
        type=Path,
        default=Path("reproduce_out"),
        help="cache and results (default: %(default)s)",
    )
    rp.add_argument(
        "--seeds",
        type=_positive_int,
        default=1,
        help="training seeds per cell (default: %(default)s)",
    )
    rp.add_argument(
        "--policy",
        default="mlp",
        choices=(*POLICIES, RECIPE),
        help="the backbone every cell trains; recipe: each task's recipe (docs/policies.md), "
        "read against the table's own expected outcome for it (default: %(default)s)",
    )
    rp.add_argument("--quick", action="store_true", help="tiny data, steps and episodes")
    _add_obs(rp, "policies read the task state, or the cameras (recorded with them)")
    rp.add_argument(
        "--episodes",
        type=_positive_int,
        default=None,
        help="ceilings: episodes a cell (default: 50)",
    )
    rp.add_argument(
        "--jobs", type=_positive_int, default=None, help="ceilings: processes at once (default: 1)"
    )
    _add_ray(rp)


def _ceilings(parser: _Parser, args: argparse.Namespace) -> None:
    # Options of the learned tables mean nothing to the scripted operators' ceilings.
    if args.seeds != 1 or args.policy != "mlp" or args.ray is not None:
        parser.error("reproduce: ceilings train nothing: --seeds, --policy and --ray do not apply")
    jobs = 1 if args.jobs is None else args.jobs
    print(ceilings(args.out, episodes=args.episodes, quick=args.quick, jobs=jobs))


def _tables(parser: _Parser, args: argparse.Namespace) -> None:
    if args.episodes is not None or args.jobs is not None:
        parser.error("reproduce: --episodes and --jobs apply to ceilings only")
    import torch

    # One thread: training and evaluation are fastest so on a small machine.
    torch.set_num_threads(1)
    groups = {"all": list(TABLES), "sweeps": list(SWEEPS)}
    for name in groups.get(args.table, [args.table]):
        result = reproduce(
            name,
            args.out,
            seeds=args.seeds,
            quick=args.quick,
            backbone=args.policy,
            ray=args.ray,
            obs=args.obs,
            device=args.device,
        )
        print(result.markdown)


def _reproduce(parser: _Parser, args: argparse.Namespace) -> int:
    run = _ceilings if args.table == "ceilings" else _tables
    try:
        run(parser, args)
    except (ReproduceError, CeilingsError) as exc:
        parser.error(f"reproduce: {exc}")
    except KeyboardInterrupt:
        # Both keep what they finished (the tables' cache, the ceilings' cells).
        sys.stderr.write("ec2c-gym: interrupted; run the same command again to continue\n")
        return 130
    return 0


def _weights(text: str) -> dict[str, float]:
    weights = {}
    for item in text.split(","):
        name, sep, value = item.partition("=")
        try:
            weights[name.strip()] = float(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected term=weight pairs, got {text!r}") from None
        if not sep or not math.isfinite(weights[name.strip()]):
            raise argparse.ArgumentTypeError(f"expected term=weight pairs, got {text!r}")
    return weights


def _with_recipe(args: argparse.Namespace) -> None:
    """The flags not given, from the recipe of the dataset's task (:mod:`ec2c_gym.policies.
    recipes`); a dataset that is no recording gets the plain defaults (training refuses it)."""
    from ec2c_gym.policies.recipes import PLAIN, recipe
    from ec2c_gym.policies.train import TrainError, recording

    try:
        env_id = recording(args.dataset)[0]
    except TrainError:
        env_id = None
    chosen = recipe(env_id, args.obs) if env_id is not None else PLAIN
    named = ("policy", "obs_history", "inpaint", "memory", "memory_of", "kept")
    filled = [name for name in named if getattr(args, name) is None]
    for name in filled:
        setattr(args, name, getattr(chosen, name))
    if env_id is not None and filled and chosen is not PLAIN:
        print(f"{env_id}'s recipe (docs/policies.md; flags override it): {chosen.describe()}")
        if chosen.recorded_with:
            print(f"  measured on demonstrations by `ec2c-gym record {chosen.recorded_with}`")


def _train(parser: _Parser, args: argparse.Namespace) -> int:
    from ec2c_gym.policies.train import TrainError, train

    _with_recipe(args)
    try:
        result = train(
            args.dataset,
            args.io,
            args.out,
            policy=args.policy,
            obs_history=args.obs_history,
            inpaint=args.inpaint,
            row_stats=args.row_stats,
            shared_pose_stats=args.shared_pose_stats,
            steps=args.steps,
            seed=args.seed,
            batch_size=args.batch,
            eval_every=args.eval_every,
            threads=args.threads,
            resume=args.resume,
            obs=args.obs,
            vision_backbone=args.vision_backbone,
            device=args.device,
            memory=args.memory,
            memory_stride=args.memory_stride,
            memory_of=args.memory_of,
            kept=args.kept,
            aux_state=args.aux_state,
        )
    except TrainError as exc:
        parser.error(f"train: {exc}")
    except KeyboardInterrupt:
        return _interrupted(args.out)
    print(
        f"{result.out}: {result.steps} steps in {result.seconds:.0f} s, best validation loss "
        f"{result.best_val_loss:.4g} at step {result.best_step}"
        + (" (stopped early)" if result.stopped_early else "")
        + f"; policy in {result.out / 'pretrained_model'}"
    )
    return 0


def _eval(parser: _Parser, args: argparse.Namespace) -> int:
    import torch

    from ec2c_gym.policies.evaluate import EvalError, evaluate

    # One thread per process is fastest on a small machine (two evaluations side by side).
    torch.set_num_threads(args.threads)
    try:
        summary = evaluate(
            args.policy,
            env_id=args.env,
            episodes=args.episodes,
            mode=args.mode,
            latency=args.latency,
            seed_start=args.seed_start,
            start_stage=args.start_stage,
            video=args.video,
            out=args.out,
            ray=args.ray,
            device=args.device,
            render=args.render,
            num_envs=args.num_envs,
        )
    except EvalError as exc:
        parser.error(f"eval: {exc}")
    print(summary.markdown(), end="")
    return 0


def _rl(parser: _Parser, args: argparse.Namespace) -> int:
    flags = {
        "obs_mode": None if args.io is None else OBS_MODES[args.io],
        "reward_weights": args.reward_weights,
        "sparse_reward": args.sparse_reward or None,
    }
    flags = {k: v for k, v in flags.items() if v is not None}
    # obs_mode is --io's alone; the reward keywords may come from either, not from both.
    twice = sorted(set(args.env_kwargs) & {"obs_mode", *flags})
    if twice:
        parser.error(f"--env-kwargs: {twice} have their own flags (--io for obs_mode)")
    # Checked before the rl extra is imported and before anything is written.
    env_kwargs = _env_kwargs(parser, args.env, {**args.env_kwargs, **flags})
    try:
        from ec2c_gym.rl.train import RLError, train_rl
    except ImportError as exc:
        parser.error(f"rl: {exc.name} is missing: pip install -e '.[rl]'")
    try:
        result = train_rl(
            args.env,
            args.algo,
            args.out,
            steps=args.steps,
            n_envs=args.n_envs,
            seed=args.seed,
            eval_every=args.eval_every,
            eval_episodes=args.eval_episodes,
            checkpoint_every=args.checkpoint_every,
            max_episode_steps=args.max_episode_steps,
            env_kwargs=env_kwargs,
            demos=args.demos,
            resume=args.resume,
            device=args.device,
        )
    except (RLError, ValueError, TypeError, gym.error.Error) as exc:
        parser.error(f"rl: {exc}")
    except KeyboardInterrupt:
        return _interrupted(args.out)
    rates = ", ".join(f"{k} {v:.2f}" for k, v in result.final.items() if k.endswith("_rate"))
    print(
        f"{result.out}: {result.timesteps} steps in {result.seconds:.0f} s; held-out {rates}; "
        f"model in {result.out / 'model.zip'}"
    )
    return 0


def _add_teleop(sub: Any) -> None:
    tp = sub.add_parser("teleop", help="drive an env live from a device in MuJoCo's viewer")
    _env_arg(tp, required=True)
    tp.add_argument("--device", required=True, help=f"one of {', '.join(DEVICES)}")
    tp.add_argument("--out", type=Path, default=None, help="record the saved episodes here")
    tp.add_argument(
        "--episodes", type=_positive_int, default=10, help="episodes to save (default: %(default)s)"
    )
    tp.add_argument(
        "--speed",
        type=_speed,
        default=0.15,
        help=f"the command's speed at a full deflection, m/s in (0, {MAX_SPEED_M_S:g}] "
        "(default: %(default)s)",
    )
    tp.add_argument(
        "--turn",
        type=_turn,
        default=1.0,
        help=f"the command's turn rate at a full deflection, rad/s in (0, {MAX_TURN_RAD_S:g}] "
        "(default: %(default)s)",
    )
    tp.add_argument(
        "--seed", type=_seed, default=0, help="the first episode's seed (default: %(default)s)"
    )
    tp.add_argument("--no-viewer", action="store_true", help="headless, as fast as it runs")
    tp.add_argument("--resume", action="store_true", help="continue the recording in --out")
    tp.add_argument(
        "--wait", action="store_true", help="hold each episode until start (space) or an input"
    )


def _teleop(parser: _Parser, args: argparse.Namespace) -> int:
    """A live session from a device; with ``--out`` recorded (docs/teleop.md)."""
    if args.env not in REGISTRY:
        parser.error(f"teleop: unknown env {args.env!r}; known: {', '.join(REGISTRY)}")
    try:
        device = make_device(args.device)
        operator = LiveOperator(device, speed=args.speed, turn=args.turn, wait_for_start=args.wait)
    except ValueError as exc:
        parser.error(f"teleop: {exc}")
    viewer = not args.no_viewer
    if args.out is not None:
        try:
            summary = record_teleop(
                args.env, device, args.out, args.episodes, viewer=viewer, speed=args.speed,
                turn=args.turn, seed=args.seed, resume=args.resume, wait_for_start=args.wait,
            )  # fmt: skip
        except RecordError as exc:
            parser.error(f"teleop: {exc}")
        print(f"{summary.out}: {summary.episodes} episodes ({summary.new_episodes} new)")
        return 0
    env = gym.make(args.env, obs_mode="EC", obs_history=1)
    session = teleop_episodes(env, operator, args.seed, viewer=viewer)
    for n, (seed, episode) in enumerate(session, start=1):
        meta = episode["meta"]
        print(f"seed {seed}: {'success' if meta['success'] else 'failure'}, {meta['steps']} ticks")
        if n >= args.episodes:
            break
    session.close()
    device.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
