"""``ec2c-gym rl``: PPO or SAC on the vector env, evaluated held-out, checkpointed, resumable.

:func:`train_rl` trains an SB3 ``MlpPolicy`` (flattened ``state`` and ``task_state``) acting
through the relative command (:mod:`ec2c_gym.rl.actions`) on ``n_envs`` environments of the
vector env, with SB3's ``VecNormalize``, and returns an :class:`RLResult`. Environment ``i`` of
training seed ``s`` starts from seed ``TRAIN_SEED_STRIDE * s + i`` (10,000 s + i). Every
``eval_every`` steps it evaluates on the same held-out episodes
(:class:`~ec2c_gym.rl.evaluation.StageEvaluator`, ``eval.csv``); every ``checkpoint_every`` steps
and on Ctrl-C it replaces ``checkpoints/last.zip`` (with its ``VecNormalize`` statistics and, for
SAC, replay buffer) atomically; at the end it writes ``model.zip``, ``vecnormalize.pkl`` and
``curve.png``. ``resume=True`` continues from the last checkpoint up to ``steps`` in all, with the
``settings.json`` it was made with. Bad arguments, or an output folder that exists without
``resume`` (or holds other settings), raise :class:`RLError`. Defaults: :data:`ALGO_DEFAULTS`.
The output folder's files: ``docs/rl.md``.
"""

from __future__ import annotations

import copy
import csv
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.pyplot as plt
from stable_baselines3.common.callbacks import BaseCallback

from ec2c_gym.rl.actions import RelativeMapping
from ec2c_gym.rl.demos import add_demonstrations, operator_transitions
from ec2c_gym.robot.checks import check_int
from ec2c_gym.torch_device import resolve_device

#: Algorithms and their SB3 settings here (everything else is SB3's default).
ALGO_DEFAULTS: dict[str, dict[str, Any]] = {
    "ppo": {
        "n_steps": 128,
        "batch_size": 512,
        "n_epochs": 5,
        "learning_rate": 3e-4,
        "gamma": 0.99,
        "gae_lambda": 0.95,
        "policy_kwargs": {"net_arch": [256, 256]},
    },
    "sac": {
        "buffer_size": 300_000,
        "batch_size": 256,
        "learning_starts": 2_000,
        "learning_rate": 3e-4,
        "gamma": 0.99,
        "policy_kwargs": {"net_arch": [256, 256]},
    },
}
#: Training seeds: environment i of seed s starts from TRAIN_SEED_STRIDE * s + i.
TRAIN_SEED_STRIDE = 10_000


class RLError(ValueError):
    """Bad arguments or an output folder that cannot be used."""


@dataclass(frozen=True)
class RLResult:
    out: Path
    timesteps: int
    seconds: float
    final: dict[str, float]


def train_rl(
    env_id: str,
    algo: str,
    out: str | Path,
    *,
    steps: int = 200_000,
    n_envs: int = 16,
    seed: int = 0,
    eval_every: int = 20_000,
    eval_episodes: int = 20,
    checkpoint_every: int = 20_000,
    max_episode_steps: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    demos: int = 0,
    resume: bool = False,
    progress: bool = True,
    device: str = "auto",
) -> RLResult:
    """Trains ``algo`` on ``env_id``; see the module docstring. ``device``: where SB3's networks
    run (:data:`~ec2c_gym.torch_device.TORCH_DEVICES`; not a setting: a run resumes on any).

    Raises:
        RLError: bad arguments, an output folder that exists without ``resume`` (or holds a
            run with other settings with it).
    """
    _check_args(algo, demos, seed, n_envs, steps, eval_every, eval_episodes, checkpoint_every)
    try:
        device = resolve_device(device)
    except ValueError as exc:
        raise RLError(str(exc)) from None
    out = Path(out)
    settings = {
        "env_id": env_id,
        "algo": algo,
        "steps": steps,
        "n_envs": n_envs,
        "seed": seed,
        "eval_every": eval_every,
        "eval_episodes": eval_episodes,
        "checkpoint_every": checkpoint_every,
        "max_episode_steps": max_episode_steps,
        "env_kwargs": env_kwargs or {},
        "demos": demos,
        "hyperparameters": copy.deepcopy(ALGO_DEFAULTS[algo]),
    }
    _check_out(out, settings, resume)
    import torch

    torch.set_num_threads(1)
    run = _Run(out, settings, device)
    try:
        run.learn(progress)
    except KeyboardInterrupt:
        run.checkpoint()
        raise
    finally:
        run.close()
    return RLResult(out, run.model.num_timesteps, run.seconds, run.last_eval)


def _check_args(algo: str, demos: Any, seed: Any, n_envs: Any, *counts: Any) -> None:
    """RLError for an unknown algorithm, demonstrations without a replay buffer, a count that
    is not a positive integer, or training seeds that could reach the held-out ones."""
    from ec2c_gym.policies.evaluate import EVAL_SEED_START

    if algo not in ALGO_DEFAULTS:
        raise RLError(f"algo must be one of {sorted(ALGO_DEFAULTS)}, got {algo!r}")
    if not isinstance(demos, int) or demos < 0 or (demos and algo != "sac"):
        raise RLError(
            f"demos must be an integer >= 0, and only with sac (a replay buffer); got "
            f"{demos!r} with {algo}"
        )
    names = ("n_envs", "steps", "eval_every", "eval_episodes", "checkpoint_every")
    for name, value in zip(names, (n_envs, *counts), strict=True):
        check_int(name, value, 1, error=RLError)
    if (
        not isinstance(seed, int)
        or seed < 0
        or n_envs > TRAIN_SEED_STRIDE
        or (TRAIN_SEED_STRIDE * seed + n_envs > EVAL_SEED_START)
    ):
        raise RLError(
            f"seed must be an integer in 0..{EVAL_SEED_START // TRAIN_SEED_STRIDE - 1} and "
            f"n_envs at most {TRAIN_SEED_STRIDE}, so that training seeds stay below the "
            f"held-out ones ({EVAL_SEED_START}..); got seed {seed!r}, n_envs {n_envs}"
        )


def _check_out(out: Path, settings: dict[str, Any], resume: bool) -> None:
    if out.exists() and not resume:
        raise RLError(f"{out} exists: pass --resume to continue it, or another --out")
    path = out / "settings.json"
    if resume and path.is_file():
        # A resumed run may go on for more steps; everything else must be as it was.
        before = {k: v for k, v in json.loads(path.read_text()).items() if k != "steps"}
        now = {k: v for k, v in json.loads(json.dumps(settings)).items() if k != "steps"}
        if before != now:
            changed = sorted(k for k in now if before.get(k) != now[k])
            raise RLError(f"{out} holds a run with other settings ({', '.join(changed)})")


class _Run:
    """The model, its envs, the evaluator and the files of one training run."""

    def __init__(self, out: Path, settings: dict[str, Any], device: str = "cpu") -> None:
        from stable_baselines3 import PPO, SAC
        from stable_baselines3.common.logger import configure
        from stable_baselines3.common.vec_env import VecNormalize

        from ec2c_gym.rl.evaluation import StageEvaluator

        self.out, self.settings = out, settings
        algo, seed = settings["algo"], settings["seed"]
        algos: dict[str, type[PPO] | type[SAC]] = {"ppo": PPO, "sac": SAC}
        cls = algos[algo]
        env = self._make_env(settings["n_envs"], TRAIN_SEED_STRIDE * seed)
        last = out / "checkpoints" / "last.zip"
        out.mkdir(parents=True, exist_ok=True)
        (out / "settings.json").write_text(json.dumps(settings, indent=1))
        if last.is_file():
            self.env = VecNormalize.load(str(last.with_name("last_vecnormalize.pkl")), env)
            self.model = cls.load(str(last), env=self.env, device=device)
            if isinstance(self.model, SAC):  # algo "sac"
                self.model.load_replay_buffer(str(last.with_name("last_replay_buffer.pkl")))
        else:
            self.env = VecNormalize(env, norm_obs=True, norm_reward=algo == "ppo", gamma=0.99)
            self.model = cls(
                "MlpPolicy",
                self.env,
                seed=seed,
                device=device,
                verbose=0,
                # A copy: SB3 adds its own entries to policy_kwargs.
                **copy.deepcopy(ALGO_DEFAULTS[algo]),
            )
            if settings["demos"]:
                self._add_demos()
        self.model.set_logger(configure(str(out / "logs"), ["csv", "tensorboard"]))
        self.evaluator = StageEvaluator(
            lambda n: self._make_env(n, None), settings["eval_episodes"]
        )
        self.last_eval: dict[str, float] = {}
        self.seconds = 0.0

    def _make_env(self, n: int, seed: int | None) -> Any:
        from ec2c_gym.rl.sb3 import make_vec_env

        s = self.settings
        return make_vec_env(
            s["env_id"],
            n,
            seed=seed,
            flatten_obs=True,
            max_episode_steps=s["max_episode_steps"],
            **s["env_kwargs"],
        )

    def _add_demos(self) -> None:
        """The operator's first ``demos`` episodes (seeds 0 ..) in the replay buffer."""

        s = self.settings
        mapping = RelativeMapping(n_arms=self.env.get_attr("n_arms")[0])
        stats = add_demonstrations(
            self.model,
            operator_transitions(
                s["env_id"],
                s["demos"],
                mapping,
                max_episode_steps=s["max_episode_steps"],
                env_kwargs=s["env_kwargs"],
            ),
        )
        (self.out / "demos.json").write_text(json.dumps(stats.__dict__, indent=1))

    def learn(self, progress: bool) -> None:
        from stable_baselines3.common.callbacks import CallbackList

        total, done = self.settings["steps"], self.model.num_timesteps
        if done == 0:
            self.evaluate()
        if done >= total:
            return
        t0 = time.perf_counter()
        callbacks = CallbackList(
            [
                _Every(self.settings["eval_every"], self.evaluate),
                _Every(self.settings["checkpoint_every"], self.checkpoint),
            ]
        )
        self.model.learn(
            total - done, callback=callbacks, reset_num_timesteps=False, progress_bar=progress
        )
        self.seconds = time.perf_counter() - t0
        if not self.last_eval or self.last_eval["timesteps"] != self.model.num_timesteps:
            self.evaluate()
        self.checkpoint()
        self.model.save(str(self.out / "model.zip"))
        self.env.save(str(self.out / "vecnormalize.pkl"))

    def evaluate(self) -> None:
        rates = self.evaluator(self.model, self.env)
        row = {"timesteps": self.model.num_timesteps, **rates.row()}
        for key, value in row.items():
            if key != "timesteps":
                self.model.logger.record(f"eval/{key}", value)
        path = self.out / "eval.csv"
        new = not path.is_file()
        with open(path, "a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(row))
            if new:
                writer.writeheader()
            writer.writerow(row)
        self.last_eval = row
        _plot(path, self.out / "curve.png")

    def checkpoint(self) -> None:
        from stable_baselines3 import SAC

        folder = self.out / "checkpoints"
        folder.mkdir(exist_ok=True)
        tmp = folder / "tmp"
        tmp.mkdir(exist_ok=True)
        self.model.save(str(tmp / "last.zip"))
        self.env.save(str(tmp / "last_vecnormalize.pkl"))
        names = ["last.zip", "last_vecnormalize.pkl"]
        if isinstance(self.model, SAC):  # algo "sac"
            self.model.save_replay_buffer(str(tmp / "last_replay_buffer.pkl"))
            names.append("last_replay_buffer.pkl")
        # The model last, so that a checkpoint whose model is there is complete.
        for name in reversed(names):
            os.replace(tmp / name, folder / name)
        tmp.rmdir()

    def close(self) -> None:
        self.env.close()
        self.evaluator.close()


class _Every(BaseCallback):
    """Runs ``fn`` every ``period`` timesteps (checked after each vector step)."""

    def __init__(self, period: int, fn: Any) -> None:
        super().__init__()
        self.period, self.fn = period, fn
        self.next: int | None = None

    def _on_step(self) -> bool:
        if self.next is None:
            self.next = (self.num_timesteps // self.period + 1) * self.period
        if self.num_timesteps >= self.next:
            self.fn()
            self.next += self.period
        return True


def _plot(csv_path: Path, png: Path) -> None:
    matplotlib.use("Agg")  # here, not at import: importing leaves a session's backend alone
    with open(csv_path) as f:
        rows = list(csv.DictReader(f))
    x = [int(r["timesteps"]) for r in rows]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for key in rows[0]:
        if key.endswith("_rate"):
            ax.plot(x, [float(r[key]) for r in rows], marker=".", label=key[: -len("_rate")])
    ax.set_xlabel("timesteps")
    ax.set_ylabel("rate (held-out episodes)")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)


__all__ = ["ALGO_DEFAULTS", "TRAIN_SEED_STRIDE", "RLError", "RLResult", "train_rl"]
