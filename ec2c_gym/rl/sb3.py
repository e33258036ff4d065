"""stable-baselines3 over the vector env: no subprocesses, one batched step for all N.

:func:`make_vec_env` builds ``gym.make_vec(id, n, vectorization_mode="vector_entry_point")``
(:class:`~ec2c_gym.envs.vector.EC2CVectorEnv`, same-step autoreset), puts the action mapping and
the observation selection on it (:mod:`ec2c_gym.rl.actions`, :mod:`ec2c_gym.rl.observations`),
and adapts it to SB3's ``VecEnv`` API with :class:`SB3VecEnv`, inside SB3's ``VecMonitor``.

Per step :class:`SB3VecEnv` converts the vector env's batched results to SB3's conventions:
``dones = terminated | truncated``, and for each environment whose episode ended an info with
``terminal_observation``, ``TimeLimit.truncated``, ``is_success`` (reached at any tick of the
episode) and ``episode_stages`` (each stage reached at any tick, accumulated with array
operations). The other environments' infos are empty dicts: SB3 reads nothing else.
Environment ``i`` of ``make_vec_env(id, n, seed=s)`` is the single env reset with seed
``s + i`` (its later episodes continue its own generator), as in the vector env.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, cast

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from ec2c_gym.rl.actions import (
    NormalizedMapping,
    RelativeMapping,
    VectorCommandWrapper,
)
from ec2c_gym.rl.observations import select_observation
from ec2c_gym.robot.checks import check_int

if TYPE_CHECKING:
    from ec2c_gym.envs.vector import EC2CVectorEnv

#: ``action`` choices of :func:`make_vec_env`: the mapping, or the env's absolute command.
ACTIONS = ("relative", "normalized", "absolute")


class SB3VecEnv(VecEnv):
    """A Gymnasium vector env with same-step autoreset seen through SB3's ``VecEnv`` API."""

    def __init__(self, venv: gym.vector.VectorEnv) -> None:
        if venv.metadata.get("autoreset_mode") is not AutoresetMode.SAME_STEP:
            raise ValueError("SB3VecEnv needs a vector env with autoreset_mode SAME_STEP")
        self.venv = venv
        self._base = cast("EC2CVectorEnv", venv.unwrapped)
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self.stage_names = tuple(self._base.task.stage_names)
        self._stages = np.zeros((self.num_envs, len(self.stage_names)), dtype=bool)
        self._success = np.zeros(self.num_envs, dtype=bool)
        self._actions: np.ndarray | None = None

    def reset(self) -> Any:
        options = self._options[0]
        if any(o != options for o in self._options):
            raise ValueError("the vector env takes one options dict for all environments")
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        # Per-environment seeds: every vector env takes a list, though gymnasium's VectorEnv
        # (and VectorWrapper) annotate ``seed`` as ``int | None``.
        obs, info = self.venv.reset(seed=seeds, options=options or None)  # type: ignore[arg-type]
        self._reset_seeds()
        self._reset_options()
        self._stages[:] = self._stage_array(info)
        self._success[:] = info["is_success"]
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> tuple[Any, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        dones = terminated | truncated
        ended = info.get("final_info", info)  # the ended episodes' last step, before resets
        self._stages |= self._stage_array(ended)
        self._success |= ended["is_success"]
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if dones.any():
            final = info["final_obs"]
            for i in np.flatnonzero(dones).tolist():
                infos[i] = {
                    "terminal_observation": _row(final, i),
                    "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
                    "is_success": bool(self._success[i]),
                    "episode_stages": dict(
                        zip(self.stage_names, self._stages[i].tolist(), strict=True)
                    ),
                }
            # The new episodes start from their reset infos (in this step's info rows).
            self._stages[dones] = self._stage_array(info)[dones]
            self._success[dones] = info["is_success"][dones]
        return obs, rewards.astype(np.float32), dones, infos

    def _stage_array(self, info: dict[str, Any]) -> np.ndarray:
        stages = info["stages"]
        return np.stack([stages[k] for k in self.stage_names], axis=1).astype(bool)

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        # Every environment shares the task and settings: the single env answers for all.
        value = getattr(self._base.single_env, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        raise AttributeError("the environments of a vector env share their attributes")

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kw: Any) -> list:
        raise AttributeError("the vector env has no per-environment methods to call")

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> list[None]:
        return [None for _ in range(self.num_envs)]


def _row(obs: Any, i: int) -> Any:
    if isinstance(obs, dict):
        return {k: v[i].copy() for k, v in obs.items()}
    return obs[i].copy()


def make_vec_env(
    env_id: str,
    n_envs: int = 8,
    *,
    seed: int | None = 0,
    action: str = "relative",
    action_kwargs: dict[str, Any] | None = None,
    flatten_obs: bool = False,
    obs_keys: tuple[str, ...] | None = None,
    max_episode_steps: int | None = None,
    nthread: int | None = None,
    monitor: bool = True,
    **env_kwargs: Any,
) -> VecEnv:
    """An SB3 ``VecEnv`` of ``n_envs`` copies of ``env_id`` on the vector env.

    Args:
        action: ``relative`` (:class:`~ec2c_gym.rl.actions.RelativeMapping`), ``normalized``
            (:class:`~ec2c_gym.rl.actions.NormalizedMapping`) or ``absolute`` (the env's own
            command Box, float64).
        action_kwargs: the mapping's fields (``max_translation_m``, ``gripper`` ...).
        flatten_obs: one flat vector (``MlpPolicy``) instead of a Dict (``MultiInputPolicy``).
        obs_keys: the observation keys (default ``state`` and ``task_state``).
        max_episode_steps: the time limit (default: the registered one).
        monitor: wrap in SB3's ``VecMonitor`` (episode returns and lengths, ``is_success``).
        **env_kwargs: the env's keyword arguments (``obs_mode``, ``reward_weights`` ...).
    """
    n = check_int("n_envs", n_envs, 1, 100_000)
    if action not in ACTIONS:
        raise ValueError(f"action must be one of {ACTIONS}, got {action!r}")
    if action == "absolute" and action_kwargs:
        raise ValueError("action_kwargs apply to the relative and normalized mappings")
    extra: dict[str, Any] = (
        {} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}
    )
    venv = gym.make_vec(
        env_id,
        num_envs=n,
        vectorization_mode="vector_entry_point",
        autoreset_mode=AutoresetMode.SAME_STEP,
        nthread=nthread,
        **extra,
        **env_kwargs,
    )
    n_arms = cast("EC2CVectorEnv", venv.unwrapped).n_arms
    if action != "absolute":
        cls = RelativeMapping if action == "relative" else NormalizedMapping
        venv = VectorCommandWrapper(venv, cls(n_arms=n_arms, **(action_kwargs or {})))
    venv = select_observation(venv, obs_keys, flat=flatten_obs)
    sb3 = SB3VecEnv(venv)
    sb3.seed(seed)
    return VecMonitor(sb3, info_keywords=("is_success",)) if monitor else sb3


__all__ = ["ACTIONS", "SB3VecEnv", "make_vec_env"]
