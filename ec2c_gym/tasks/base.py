"""The task layer: what a task is, independent of the env that drives it.

A :class:`Task` is configuration (its keyword arguments, validated once) plus ids resolved once
against the compiled model by :meth:`Task.bind`, which also builds its compiled hooks
(``ec2c_gym._core.TaskHooks``, from :meth:`Task.hooks_config`). It keeps no per-episode state:
its hooks take the simulation state (an ``MjData`` or one row of a ``mujoco.batch.Batch``) and
the episode's :class:`TaskRecord`. Once per episode, in Python: ``reset(data, rng, options) ->
record`` (writes only state fields), ``after_forward(data, record)``, ``episode_masses(record)``.
Once per tick, compiled, over one simulation or N: the mechanisms (the only hook that writes the
record's ``live`` fields or the state), the pure evaluation (:class:`Evaluation`: stages,
success, failure, unweighted reward terms), the task state as its cameras see it
(:mod:`ec2c_gym.tasks.perception`, declared by :attr:`Task.state_kinds`) and the TCP wrench.
:class:`ec2c_gym.envs.EC2CEnv` and :class:`ec2c_gym.envs.vector.EC2CVectorEnv` drive them;
:meth:`Task.update`, :meth:`Task.evaluate` and :meth:`Task.task_state` run them on one
``MjData``. Details: ``docs/envs.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

import mujoco
import numpy as np

from ec2c_gym import _core
from ec2c_gym.robot.config import CONTROL_DT_S
from ec2c_gym.robot.constants import MJCF_DIR
from ec2c_gym.tasks.hidden import Hidden
from ec2c_gym.tasks.observed import Observed
from ec2c_gym.tasks.perception import CALIBRATION_DIM, StateView, parse_view

if TYPE_CHECKING:
    from ec2c_gym.robot.arm import Arm

#: The MjData fields the compiled hooks read, in the order ``TaskHooks.tick`` takes them.
HOOK_FIELDS: tuple[str, ...] = tuple(_core.TaskHooks.FIELDS)


class SimData(Protocol):
    """What the task layer reads of a simulation's state: these fields of an ``MjData``, each an
    array; a vector env's row holds the same (``ec2c_gym.envs.views.BatchRow``). The task's
    hooks and accessors take one, its ``reset`` and belief hook the ``MjData`` itself."""

    qpos: np.ndarray
    qvel: np.ndarray
    ctrl: np.ndarray
    mocap_pos: np.ndarray
    mocap_quat: np.ndarray
    eq_active: np.ndarray
    xpos: np.ndarray
    xmat: np.ndarray
    site_xpos: np.ndarray
    site_xmat: np.ndarray
    geom_xpos: np.ndarray
    geom_xmat: np.ndarray
    sensordata: np.ndarray
    cam_xpos: np.ndarray
    cam_xmat: np.ndarray


def hook_fields(data: SimData) -> tuple[np.ndarray, ...]:
    """The :data:`HOOK_FIELDS` of one ``MjData`` (or batch row) with a leading axis of 1."""
    return tuple(getattr(data, name)[None] for name in HOOK_FIELDS)


@dataclass(frozen=True)
class RecordField:
    """Where one named field lives in a record's ``params`` or ``live`` vector."""

    vector: str
    offset: int
    length: int
    #: ``f`` a real number, ``b`` a flag (0 / 1), ``i`` a whole number.
    kind: str


class TaskRecord:
    """Per-episode state of a task: two float vectors whose named fields the compiled hooks'
    layout gives (``TaskHooks.layout()``, listed in each task module's docstring).

    * ``params``: fixed for the episode, written by the task's ``reset`` and ``after_forward``;
    * ``live``: carried from tick to tick, written only by the compiled mechanisms.

    A field reads as a float, a bool or an int (one value) or as an array (a view for real
    numbers, a copy for flags); assigning a field writes it (tests use it to set a stage).
    The vectors may be rows of a vector env's (N, ...) arrays: the record then follows them.
    """

    __slots__ = ("_fields", "live", "params")

    def __init__(self, fields: dict[str, RecordField], params: np.ndarray, live: np.ndarray):
        object.__setattr__(self, "_fields", fields)
        object.__setattr__(self, "params", params)
        object.__setattr__(self, "live", live)

    def _slot(self, name: str) -> tuple[RecordField, np.ndarray]:
        try:
            f = self._fields[name]
        except KeyError:
            raise AttributeError(f"this task's record has no field {name!r}") from None
        return f, self.params if f.vector == "params" else self.live

    def __getattr__(self, name: str) -> Any:
        f, vec = self._slot(name)
        values = vec[f.offset : f.offset + f.length]
        if f.length == 1:
            v = float(values[0])
            return bool(v) if f.kind == "b" else int(v) if f.kind == "i" else v
        return values > 0.5 if f.kind == "b" else values

    def __setattr__(self, name: str, value: Any) -> None:
        f, vec = self._slot(name)
        vec[f.offset : f.offset + f.length] = np.asarray(value, dtype=float).ravel()

    def __repr__(self) -> str:
        values = ", ".join(f"{k}={getattr(self, k)!r}" for k in self._fields)
        return f"TaskRecord({values})"

    def __reduce__(self) -> tuple:
        return (TaskRecord, (self._fields, self.params, self.live))

    def copy(self) -> TaskRecord:
        """An independent copy (for get_state/set_state)."""
        return TaskRecord(self._fields, self.params.copy(), self.live.copy())

    def view(self, params: np.ndarray, live: np.ndarray) -> TaskRecord:
        """A record of the same task over other vectors (a vector env's rows)."""
        return TaskRecord(self._fields, params, live)


@dataclass(frozen=True)
class Evaluation:
    """What :meth:`Task.evaluate` says about the current state."""

    stages: dict[str, bool]
    success: bool
    #: The reward terms, unweighted, in :attr:`Task.reward_weights` order.
    terms: tuple[float, ...]
    #: The task failed irrecoverably (the episode terminates).
    failed: bool = False
    #: The task's measurements by name (``TaskHooks.measure_names``: the plug's insertion
    #: depths).
    measures: dict[str, float] = field(default_factory=dict)


def sensor_adrs(model: mujoco.MjModel, *names: str) -> np.ndarray:
    """The ``sensordata`` addresses of the named sensors (first value of each)."""
    return np.array([int(model.sensor(n).adr[0]) for n in names])


def free_joint_slices(model: mujoco.MjModel, joint: str) -> tuple[slice, slice]:
    """The ``qpos`` (7) and ``qvel`` (6) slices of a free joint."""
    j = model.joint(joint)
    q, v = int(j.qposadr[0]), int(j.dofadr[0])
    return slice(q, q + 7), slice(v, v + 6)


def arms_config(arms: list[Arm]) -> dict[str, Any]:
    """The TCP-wrench inputs of the arms, as every task's hooks config holds them."""
    return {
        "arm_tcp": [int(a.tcp_site) for a in arms],
        "arm_base": [int(a.base_body) for a in arms],
        "arm_sensor_counts": [len(a.sensor_adrs) for a in arms],
        "arm_sensors": [adr for a in arms for adr in a.sensor_adrs],
    }


def grip_config(arm: Arm, touch: np.ndarray, tcp: int, object_width: float) -> dict[str, Any]:
    """The grasp inputs of the arm that grasps (``rust/tasks/grip.rs``): its finger slides
    (whose sum is the gripper width), the touch sensors on the object, the TCP site and the
    object's width across the fingers (m).

    A grasp is both touch sensors reading contact with the gripper open at least half the
    object's width: closed fingers pressing on the object's top touch it too, no grasp.
    """
    return {
        "fingers": [int(a) for a in arm.finger_qpos_adr],
        "touch": [int(a) for a in touch],
        "tcp": int(tcp),
        "object_width": object_width,
    }


def layout_slices(owner: str, layout: Any) -> dict[str, slice]:
    """The slices of a :attr:`Task.task_state_layout` by slot name (TypeError or ValueError
    naming ``owner`` and the bad slot)."""
    if not isinstance(layout, tuple):
        raise TypeError(f"{owner}.task_state_layout must be a tuple, got {type(layout).__name__}")
    out: dict[str, slice] = {}
    at = 0
    for slot in layout:
        ok = isinstance(slot, tuple) and len(slot) == 2 and isinstance(slot[0], str)
        if not ok or not slot[0].isidentifier() or type(slot[1]) is not int or slot[1] < 1:
            raise ValueError(f"{owner}.task_state_layout: {slot!r} is not (name, entries >= 1)")
        if slot[0] in out:
            raise ValueError(f"{owner}.task_state_layout names {slot[0]!r} twice")
        out[slot[0]] = slice(at, at + slot[1])
        at += slot[1]
    return out


class Task:
    """Base class of the tasks; see the module docstring for the hooks."""

    #: The compiled hooks' kind (``ec2c_gym._core.TaskHooks``).
    kind: ClassVar[str]
    #: MJCF file of the task, relative to the package's ``assets/mjcf`` folder.
    xml_file: ClassVar[str]
    #: Name prefix of each arm in the scene, in action order.
    arm_prefixes: ClassVar[tuple[str, ...]] = ("",)
    #: The task state's slots in order, each ``(name, entries)``: what the env's docstring
    #: lists and the belief hooks read by name (:attr:`state_slices`).
    task_state_layout: ClassVar[tuple[tuple[str, int], ...]] = ()
    #: Length of the task-state vector: the layout's total (set with the layout; never declared).
    task_state_dim: ClassVar[int] = 0
    #: Each slot's entries in the task state, by name (set with the layout).
    state_slices: ClassVar[dict[str, slice]] = {}
    #: The keys of :attr:`Evaluation.stages`, in the task's order (``evaluate`` builds its
    #: stages from them with :meth:`stages`).
    stage_names: ClassVar[tuple[str, ...]]
    #: Nominal episode length (s): the registered time limit.
    episode_s: ClassVar[float]
    #: End the episode (terminated) once the task is solved.
    terminate_on_success: ClassVar[bool] = True
    #: ``reset(options=...)`` keys this task understands, with their meaning.
    reset_options: ClassVar[dict[str, str]] = {}
    #: The reward terms and their default weights, in order (each term is documented in the
    #: env's Rewards section; :class:`~ec2c_gym.tasks.reward.Reward` weighs them).
    reward_weights: ClassVar[dict[str, float]]
    #: Which camera sees each task-state entry and what it is: runs ``camera:letters``, one
    #: letter per entry (:func:`ec2c_gym.tasks.perception.parse_view`, checked at bind time).
    state_kinds: ClassVar[str]
    #: The vertical contact force an observer infers from the servo's offset, ``(N per m of
    #: E_z - C_z, N)`` (:func:`~ec2c_gym.tasks.observed.felt_force`), fitted on the operator's
    #: episodes; None where no operator needs a force.
    force_law: ClassVar[tuple[float, float] | None] = None
    #: The hidden contact parameters an episode draws (:mod:`ec2c_gym.tasks.hidden`; every
    #: arm's servo adds its own).
    hidden: ClassVar[tuple[Hidden, ...]] = ()
    #: The camera that frames the whole task: ``render()``'s default and the demo's videos.
    overview_camera: ClassVar[str] = "overview"
    #: :attr:`state_kinds` parsed (by :meth:`bind`).
    view: StateView

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "task_state_dim" in cls.__dict__ or "state_slices" in cls.__dict__:
            raise TypeError(f"{cls.__name__}: declare task_state_layout, the size follows from it")
        cls.state_slices = layout_slices(cls.__name__, cls.task_state_layout)
        cls.task_state_dim = sum(size for _, size in cls.task_state_layout)

    @classmethod
    def episode_steps(cls) -> int:
        """The time limit in control ticks (:attr:`episode_s` at 60 Hz, ``max_episode_steps``)."""
        return round(cls.episode_s / CONTROL_DT_S)

    @property
    def noise_std(self) -> np.ndarray:
        """Per-frame jitter std of each task-state entry (the camera model)."""
        return self.view.jitter_std

    @property
    def calibration_std(self) -> np.ndarray:
        """The (cameras, 6) std of each camera's per-episode calibration error (rotation,
        rad, then translation, m, about and along the camera's axes)."""
        return self.view.calibration_std

    def stages(self, *flags: bool) -> dict[str, bool]:
        """The stage flags, one per :attr:`stage_names` entry, in order."""
        return dict(zip(self.stage_names, (bool(f) for f in flags), strict=True))

    def model_path(self) -> Path:
        """The task's MJCF file."""
        return MJCF_DIR / self.xml_file

    def load_model(self) -> mujoco.MjModel:
        """Compile the task's scene (once per env); a task may build it with ``MjSpec``."""
        return mujoco.MjModel.from_xml_path(str(self.model_path()))

    def bind(self, model: mujoco.MjModel, arms: list[Arm]) -> None:
        """Resolve names to ids (once per model) and build the compiled hooks."""
        self.resolve(model, arms)
        self.view = parse_view(self.state_kinds, self.task_state_dim)
        config = {**arms_config(arms), **self.view.hooks_config(model), **self.hooks_config()}
        hooks = _core.TaskHooks(self.kind, config)
        expected = (tuple(hooks.stage_names), tuple(hooks.term_names), hooks.state_dim)
        declared = (self.stage_names, tuple(self.reward_weights), self.task_state_dim)
        if expected != declared:
            raise RuntimeError(f"{type(self).__name__} declares {declared}, its hooks {expected}")
        layout = hooks.layout()
        self._record_fields = {
            name: RecordField(vector, offset, length, kind)
            for vector in ("params", "live")
            for name, offset, length, kind in layout[vector]
        }
        self._record_sizes = {v: sum(f[2] for f in layout[v]) for v in ("params", "live")}
        self.hooks = hooks
        scratch = mujoco.MjData(model)
        mujoco.mj_kinematics(model, scratch)
        #: Each arm's base in the world: position (3) and rotation (3, 3); E is in that frame.
        self.arm_bases = tuple(
            (scratch.xpos[a.base_body].copy(), scratch.xmat[a.base_body].reshape(3, 3).copy())
            for a in arms
        )

    def perceived(self, obs: dict[str, Any]) -> np.ndarray:
        """The observation's task state with each camera's calibration cancelled as far as the
        hands it sees allow (:meth:`~ec2c_gym.tasks.perception.StateView.relative_to_hands`,
        the hands' true positions from the latest E): what an observer makes of the estimates
        of objects and grippers seen together."""
        latest = np.asarray(obs["execution"], dtype=np.float64)[-1]
        bases = enumerate(self.arm_bases)
        tcp = np.array([p + r @ latest[7 * a : 7 * a + 3] for a, (p, r) in bases])
        return self.view.relative_to_hands(np.asarray(obs["task_state"], dtype=np.float64), tcp)

    def resolve(self, model: mujoco.MjModel, arms: list[Arm]) -> None:
        """Resolve the names the task's Python hooks and accessors use to ids."""

    def hooks_config(self) -> dict[str, Any]:
        """The ids and constants of the compiled hooks (after :meth:`resolve`)."""
        return {}

    def new_record(self, **params: Any) -> TaskRecord:
        """A fresh record: every field 0, then the given params fields set."""
        record = TaskRecord(
            self._record_fields,
            np.zeros(self._record_sizes["params"]),
            np.zeros(self._record_sizes["live"]),
        )
        for name, value in params.items():
            setattr(record, name, value)
        return record

    def run_hooks(self, data: SimData, record: TaskRecord, update: bool) -> _core.TickResult:
        """The compiled hooks once on one ``MjData``, weights 1 and no perception error (for
        tools)."""
        return self.hooks.tick(
            hook_fields(data),
            data.eq_active[None],
            record.params,
            record.live,
            ids=None,
            update=update,
            weights=(1.0,) * len(self.reward_weights),
            noise=np.zeros((1, 1, self.task_state_dim)),
            ticks=np.zeros(1, dtype=np.int64),
            calibration=np.zeros((1, len(self.view.cameras), CALIBRATION_DIM)),
        )

    def update(self, data: SimData, record: TaskRecord) -> None:
        """Advance the task's mechanisms after physics (what a step does before evaluating)."""
        self.run_hooks(data, record, update=True)

    def evaluate(self, data: SimData, record: TaskRecord) -> Evaluation:
        """The task's verdict on ``data`` (pure)."""
        out = self.run_hooks(data, record, False)
        return Evaluation(
            self.stages(*out.stages[:, 0]),
            bool(out.success[0]),
            tuple(out.weighted[:, 0].tolist()),
            bool(out.failed[0]),
            dict(zip(self.hooks.measure_names, out.measures[0].tolist(), strict=True)),
        )

    def task_state(self, data: SimData, record: TaskRecord) -> np.ndarray:
        """The noiseless task state of ``data``."""
        return self.run_hooks(data, record, update=False).state[0]

    def static_masses(self) -> dict[str, float]:
        """Body masses (kg, by body name) the task's keyword arguments fix for every episode."""
        return {}

    def check_options(self, options: dict[str, Any]) -> None:
        """Validate this task's reset options (unknown keys are caught by the driver)."""

    def reset(
        self, data: mujoco.MjData, rng: np.random.Generator, options: dict[str, Any]
    ) -> TaskRecord:
        raise NotImplementedError

    def after_forward(self, data: mujoco.MjData, record: TaskRecord) -> None:
        """Cache what stays fixed during the episode (called after the reset's forward pass)."""

    def believe(
        self, model: mujoco.MjModel, data: mujoco.MjData, record: TaskRecord, seen: Observed
    ) -> None:
        """Write what an observation implies into ``data`` (an ``MjData`` of this task's model)
        and ``record`` (a record of this task): the objects at the task state's estimates, and
        the record fields and fixtures the accessors read, from what the observation holds
        (:mod:`ec2c_gym.tasks.observed`). The caller runs the kinematics afterwards."""
        raise NotImplementedError(f"{type(self).__name__} has no belief hook")

    @property
    def kept_width(self) -> int:
        """Numbers :meth:`keep` returns; 0: the observer keeps nothing a policy lacks."""
        return 0

    def keep(self, task_state: np.ndarray, kept: np.ndarray | None) -> np.ndarray:
        """What the task's observer keeps from an episode's task states, after seeing
        ``task_state`` (one tick's), given what it kept at the tick before (None at the
        episode's first tick): a policy's keyframe memory
        (:class:`~ec2c_gym.envs.memory.KeptEstimate`). ``ValueError`` for a task that keeps
        nothing (:attr:`kept_width` 0)."""
        raise ValueError(f"{type(self).__name__} keeps nothing from earlier frames")

    def believed_hidden(self, seen: Observed) -> dict[str, float]:
        """The hidden contact parameters the observer has felt (by name, in the units of
        :meth:`~ec2c_gym.tasks.hidden.HiddenModel.as_dict`), from what :meth:`believe` kept in
        ``seen.kept``; a planner's world takes them and leaves the rest nominal. None felt here
        (an empty dict)."""
        return {}

    def apply_visuals(self, model: mujoco.MjModel, record: TaskRecord) -> None:
        """Write what the record changes in the scene's looks (called before rendering)."""

    def episode_masses(self, record: TaskRecord) -> dict[int, float]:
        """Body masses (kg, by body id) to set from the nominal model for this episode."""
        return {}

    def episode_params(self, record: TaskRecord) -> dict[str, Any]:
        """The episode's physical parameters worth recording (masses, mass class)."""
        return {}
