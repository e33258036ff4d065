"""LeRobot's env registry on these envs: ``lerobot-eval --env.type=ec2c`` and ``lerobot-train``'s
periodic evaluation, for any LeRobot policy trained on our recordings as recorded.

:class:`EC2CEnvConfig` is LeRobot ``EnvConfig`` type ``"ec2c"``, found by LeRobot's plugin
discovery (``--env.discover_packages_path=ec2c_gym.policies``, which imports the policies too).
``--env.task`` names an id; LeRobot makes it as ``gym.make("ec2c/<id>", ...)``, an id of the
``ec2c`` namespace that importing this module registers for every task: the task's env
(``obs_mode="EC"``, T_obs 1, one step a 60 Hz tick, as recorded) behind
:class:`LeRobotObservation`, which hands out the keys LeRobot's ``preprocess_observation`` maps
(``agent_pos``: the latest [E, C], ``observation.state``; ``environment_state``: the task state;
``pixels``: the cameras). The config's ``features`` and ``features_map`` say the same, so a
policy trained on a recording evaluates without a rename map. The I/O views of ``ec2c-gym
train`` (E2C, C2C, 20 Hz targets relative to E) run through ``ec2c-gym eval`` instead. The env
renders its overview camera, so LeRobot's evaluator writes every episode's video.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
from gymnasium import spaces
from gymnasium.envs.registration import register, registry
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig

from ec2c_gym.datasets.parts import FPS
from ec2c_gym.envs.base import EC2CEnv
from ec2c_gym.envs.registry import PLUG_CLEAR, REGISTRY, entry
from ec2c_gym.robot.checks import check_int
from ec2c_gym.robot.config import camera_feature

#: The Gymnasium namespace of the LeRobot-facing ids (``ec2c/EC2C-PlugClear-v8``).
NAMESPACE = "ec2c"
#: LeRobot's observation keys (its ``preprocess_observation``) and the policy keys they become.
FEATURES_MAP = {
    "action": "action",
    "agent_pos": "observation.state",
    "environment_state": "observation.environment_state",
}


class LeRobotObservation(gym.ObservationWrapper):
    """An EC2C env's observation under LeRobot's env keys (see the module docstring).

    ``task`` and ``task_description`` are the task's instruction (what pi0 and SmolVLA read).
    LeRobot looks for them on the outermost env of its vector env, and Gymnasium 1.x wrappers
    do not forward attributes, so the ``ec2c`` ids are registered without Gymnasium's own
    wrappers (no order enforcer, no passive checker, as LeRobot makes them; the time limit
    inside the entry point) and this wrapper is what ``gym.make`` returns.
    """

    def __init__(self, env: EC2CEnv, task_description: str = "") -> None:
        super().__init__(env)
        config = env.unwrapped.obs_config  # type: ignore[attr-defined]
        if config.obs_mode != "EC" or config.obs_history != 1:
            raise ValueError("LeRobotObservation needs obs_mode='EC' and obs_history=1")
        inner = env.observation_space
        obs: dict[str, spaces.Space] = {"agent_pos": inner["state"]}
        if "task_state" in inner.spaces:
            obs["environment_state"] = inner["task_state"]
        if "images" in inner.spaces:
            obs["pixels"] = inner["images"]
        self.observation_space = spaces.Dict(obs)
        #: The dataset's language instruction (LeRobot's ``task``).
        self.task_description = task_description
        #: The same text, under the other name LeRobot's evaluator reads.
        self.task = task_description

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        out = {"agent_pos": observation["state"]}
        if "task_state" in observation:
            out["environment_state"] = observation["task_state"]
        if "images" in observation:
            out["pixels"] = observation["images"]
        return out


def make_lerobot_env(env_id: str, episode_length: int | None = None, **kwargs: Any) -> gym.Env:
    """The entry point of ``ec2c/<env_id>``: ``env_id`` observed as LeRobot reads it, cut at
    ``episode_length`` ticks (default: the task's limit), the outermost wrapper (a
    ``max_episode_steps`` given to ``gym.make`` would wrap it in another time limit)."""
    e = entry(env_id)
    env = e.env_class(obs_mode="EC", obs_history=1, **kwargs)
    limited = gym.wrappers.TimeLimit(env, episode_length or e.max_episode_steps)
    return LeRobotObservation(limited, e.task_text)  # type: ignore[arg-type]


@EnvConfig.register_subclass("ec2c")
@dataclass
class EC2CEnvConfig(EnvConfig):
    """LeRobot's config of an EC2C env (``--env.type=ec2c``; the fields are ``--env.<name>``).

    Attributes:
        task: the env id (``EC2C-PlugClear-v8``).
        cameras: camera names rendered into ``observation.images.<camera>``.
        observation_height, observation_width: the cameras' image size (pixels).
        episode_length: the time limit in control ticks (None: the registered one).
        contact_variation: the hidden contact variation's scale (``docs/hidden.md``).
        render_height, render_width: the size of the overview camera's frames LeRobot's
            evaluator writes as videos (pixels).
    """

    task: str | None = PLUG_CLEAR
    fps: int = FPS
    cameras: list[str] = field(default_factory=list)
    observation_height: int = 96
    observation_width: int = 96
    episode_length: int | None = None
    contact_variation: float = 1.0
    render_height: int = 240
    render_width: int = 320

    def __post_init__(self) -> None:
        task = entry(str(self.task)).env_class.task_class
        n_arms = len(task.arm_prefixes)
        self.features = {
            "action": PolicyFeature(type=FeatureType.ACTION, shape=(7 * n_arms,)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(14 * n_arms,)),
            "environment_state": PolicyFeature(type=FeatureType.ENV, shape=(task.task_state_dim,)),
        }
        self.features_map = dict(FEATURES_MAP)
        shape = (self.observation_height, self.observation_width, 3)
        for cam in self.cameras:
            self.features[f"pixels/{cam}"] = PolicyFeature(type=FeatureType.VISUAL, shape=shape)
            self.features_map[f"pixels/{cam}"] = camera_feature(cam)
        if self.episode_length is not None:
            check_int("episode_length", self.episode_length, 1, 10**7)

    @property
    def package_name(self) -> str:
        return __name__

    @property
    def gym_id(self) -> str:
        return f"{NAMESPACE}/{self.task}"

    @property
    def gym_kwargs(self) -> dict[str, Any]:
        kwargs: dict[str, Any] = {
            "cameras": tuple(self.cameras),
            "image_size": (self.observation_height, self.observation_width),
            "contact_variation": self.contact_variation,
            "render_mode": "rgb_array",
            "render_size": (self.render_height, self.render_width),
        }
        if self.episode_length is not None:
            kwargs["episode_length"] = self.episode_length
        return kwargs


def register_lerobot_ids() -> None:
    """Register ``ec2c/<id>`` for every id (idempotent; importing this module calls it)."""
    for env_id in REGISTRY:
        name = f"{NAMESPACE}/{env_id}"
        if name not in registry:
            register(
                id=name,
                entry_point=f"{__name__}:make_lerobot_env",
                kwargs={"env_id": env_id},
                order_enforce=False,
                disable_env_checker=True,  # LeRobot's default; the ids' own envs are checked
            )


register_lerobot_ids()

__all__ = ["EC2CEnvConfig", "LeRobotObservation", "make_lerobot_env", "register_lerobot_ids"]
