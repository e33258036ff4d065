"""Rust core of ec2c_gym: ARX-R5 kinematics and damped-least-squares IK, 7-D pose mismatch,
observation histories (E / C / EC) and the per-step task-space stack (ArmStack).

Conventions
-----------
* A 7-D pose is ``[x, y, z, roll, pitch, yaw, gripper_width]`` (m, rad, m) in the arm's base
  frame. Roll-pitch-yaw is URDF / extrinsic XYZ: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``.
  Extraction returns pitch in ``[-pi/2, pi/2]`` and roll, yaw in ``(-pi, pi]``.
* The mismatch ``C ⊖ E`` is ``[p_c - p_e, rotvec(R_c @ R_e.T), w_c - w_e]``: base-frame position
  difference, rotation vector (axis * angle, angle in ``[0, pi]``, base frame) of the rotation
  taking the executed orientation to the commanded one, gripper-width difference.
* Inputs are array-likes of float64 (other dtypes and lists are converted); every array returned
  is a fresh float64 array owned by the caller.
* Errors are :class:`CoreError` (a :class:`ValueError`) or its subclasses :class:`ShapeError` and
  :class:`NonFiniteError`; inputs that cannot be converted to float64 raise :class:`TypeError`.
"""

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, Literal, TypedDict, final, type_check_only

import numpy as np
import numpy.typing as npt

# Checked against the compiled module by ``python -m mypy.stubtest ec2c_gym._core`` (CI). The
# pyclasses below are ``@final`` because PyO3 types cannot be subclassed from Python (that also
# makes ``@disjoint_base`` redundant), and their constructors are stubbed as ``__new__`` because
# that is where PyO3 takes the arguments (``#[new]``).

__all__ = [
    "ArmKinematics",
    "ArmStack",
    "ArmStackBatch",
    "ChunkExecutor",
    "CoreError",
    "IkSolution",
    "InferencePrefix",
    "LatencyModel",
    "NonFiniteError",
    "ShapeError",
    "StackCommand",
    "TaskHooks",
    "TickResult",
    "__version__",
    "apply_pose_delta",
    "latency_to_ticks",
    "pose_delta",
    "pose_mismatch",
    "wrap_angle",
]

__version__: str

_F64 = npt.NDArray[np.float64]
_ArrayLike = npt.ArrayLike

class CoreError(ValueError):
    """Base class of the errors raised by ec2c_gym._core (a ValueError)."""

class ShapeError(CoreError):
    """An input has the wrong number of values or the wrong shape."""

class NonFiniteError(CoreError):
    """An input contains NaN or an infinity."""

@final
class ArmKinematics:
    """Kinematics of a serial arm with six revolute joints and a fixed tool centre point (TCP).

    Joint ``i`` has a fixed origin relative to its parent body (``joint_pos[i]``,
    ``joint_quat[i]``, as MuJoCo's ``body_pos`` / ``body_quat``, quaternion order w, x, y, z) and
    a unit axis in its own frame (``joint_axis[i]``, MuJoCo's ``jnt_axis``); the joint rotation
    is applied after the origin: ``T_i = T_origin_i @ Rot(axis_i, q_i)``. The TCP is a fixed
    transform ``(tcp_pos, tcp_quat)`` in the last link.

    Args:
        joint_pos: ``(6, 3)`` origin translations (m).
        joint_quat: ``(6, 4)`` origin rotations, w x y z (normalised here).
        joint_axis: ``(6, 3)`` joint axes (normalised here; must be non-zero).
        tcp_pos: ``(3,)`` TCP translation in the last link (m).
        tcp_quat: ``(4,)`` TCP rotation in the last link, w x y z.
        q_lower: ``(6,)`` lower joint limits (rad).
        q_upper: ``(6,)`` upper joint limits (rad), each above the lower limit.

    Raises:
        ShapeError: an argument has the wrong shape.
        NonFiniteError: an argument contains NaN or inf.
        CoreError: a zero axis or quaternion, or ``q_lower >= q_upper``.
    """

    def __new__(
        cls,
        joint_pos: _ArrayLike,
        joint_quat: _ArrayLike,
        joint_axis: _ArrayLike,
        tcp_pos: _ArrayLike,
        tcp_quat: _ArrayLike,
        q_lower: _ArrayLike,
        q_upper: _ArrayLike,
    ) -> ArmKinematics: ...
    @staticmethod
    def arx_r5() -> ArmKinematics:
        """The ARX-R5 chain of DESIGN.md §3 (public URDF): axes z, y, y, y, z, x, TCP
        ``(0.0866, 0, 0)`` in link6."""
    @property
    def q_lower(self) -> _F64:
        """Lower joint limits ``(6,)`` (rad), a copy."""
    @property
    def q_upper(self) -> _F64:
        """Upper joint limits ``(6,)`` (rad), a copy."""
    def fk(self, q: _ArrayLike) -> _F64:
        """TCP pose ``(6,)`` ``[x, y, z, roll, pitch, yaw]`` in the base frame for joints ``q``
        ``(6,)``."""
    def fk_matrix(self, q: _ArrayLike) -> _F64:
        """TCP pose as a ``(4, 4)`` homogeneous transform in the base frame."""
    def jacobian(self, q: _ArrayLike) -> _F64:
        """Geometric Jacobian ``(6, 6)`` of the TCP: rows 0-2 linear velocity, rows 3-5 angular
        velocity, both in the base frame; column ``i`` is joint ``i``."""
    def ik(
        self,
        target: _ArrayLike,
        q_init: _ArrayLike,
        tol_pos_m: float = 1e-5,
        tol_rot_rad: float = 1e-5,
        max_iters: int = 100,
    ) -> IkSolution:
        """Inverse kinematics for ``target`` ``(6,)`` ``[x, y, z, roll, pitch, yaw]``.

        Damped least squares (Levenberg-Marquardt step control) on the error
        ``[p_target - p, rotvec(R_target @ R.T)]``, warm-started from ``q_init`` ``(6,)``, joints
        clamped into their limits every iteration. If it does not converge within ``max_iters``
        iterations it retries from deterministic seeds (range midpoint and fixed fractions of
        the ranges) and returns the first converged solution or else the best one.

        Returns:
            An :class:`IkSolution`: joints ``q`` ``(6,)`` (always inside the limits),
            ``converged`` (both tolerances met), the final position error ``pos_err_m`` (m) and
            rotation error angle ``rot_err_rad`` (rad).
        """

@final
class IkSolution:
    """What :meth:`ArmKinematics.ik` found, by name (read-only; built only by ``ik``)."""

    @property
    def q(self) -> _F64:
        """The joints ``(6,)``, always inside the joint limits."""
    @property
    def converged(self) -> bool:
        """Whether both tolerances were met."""
    @property
    def pos_err_m(self) -> float:
        """The final position error (m)."""
    @property
    def rot_err_rad(self) -> float:
        """The final rotation error angle (rad)."""

@final
class StackCommand:
    """What :meth:`ArmStack.command` (one stack) and :meth:`ArmStackBatch.command` (``n`` rows,
    a leading ``n`` axis on every field) computed, by name (read-only)."""

    @property
    def joint_targets(self) -> _F64:
        """Joint targets ``(6 * n_arms,)`` (batch: ``(n, 6 * n_arms)``)."""
    @property
    def gripper_targets(self) -> _F64:
        """Gripper targets ``(n_arms,)`` (batch: ``(n, n_arms)``)."""
    @property
    def clipped(self) -> bool | npt.NDArray[np.bool_]:
        """Whether clipping moved any component by more than 1e-12 (batch: ``(n,)``)."""
    @property
    def ik_converged(self) -> bool | npt.NDArray[np.bool_]:
        """Whether IK met its tolerances for every arm (batch: ``(n,)``)."""

@type_check_only
class Observation(TypedDict):
    """What :meth:`ArmStack.observe` returns (fresh arrays; ``n = 7 * n_arms``): a plain dict
    at runtime, this class exists only for type checkers."""

    execution_now: _F64
    """``(n,)`` execution E: FK of the measured joints plus measured gripper width."""
    command_now: _F64
    """``(n,)`` current command C (last clipped command; E right after reset)."""
    mismatch: _F64
    """``(n,)`` mismatch C ⊖ E per arm."""
    execution: _F64
    """``(obs_history, n)`` execution window, oldest row first."""
    command: _F64
    """``(obs_history, n)`` command window, oldest row first."""
    state: _F64
    """``(state_dim,)`` flattened per timestep oldest to newest: ``[E_t]`` (mode "E"),
    ``[C_t]`` ("C") or ``[E_t, C_t]`` ("EC")."""

@final
class ArmStack:
    """The per-step task-space stack for 1 or 2 arms.

    Per control tick call :meth:`command` with the action (the command C, 7 values per arm,
    arm-major) and, after physics, :meth:`observe` with the measured joints and gripper widths.

    Args:
        arms: one :class:`ArmKinematics` per arm (1 or 2).
        obs_history: window length ``T_obs >= 1``.
        obs_mode: ``"E"``, ``"C"`` or ``"EC"``: which streams the flattened ``state`` holds.
        workspace_low: lower bounds, ``(n_arms, 7)`` or ``(7 * n_arms,)``, per arm
            ``x, y, z, roll, pitch, yaw, gripper``. May be ``-inf``, not NaN. Angle bounds apply
            after wrapping the commanded angles to ``(-pi, pi]``.
        workspace_high: upper bounds, same shape, ``>= workspace_low``.
        ik_tol_pos_m: IK position tolerance (m).
        ik_tol_rot_rad: IK rotation tolerance (rad).
        ik_max_iters: IK iterations per attempt.
        ik_max_seeds: how many deterministic seeds IK retries from when the warm start fails
            (0: never leave the warm-started branch; such retries may jump to another IK branch).

    Raises:
        ShapeError, NonFiniteError, CoreError: invalid arguments.
    """

    def __new__(
        cls,
        arms: Sequence[ArmKinematics],
        obs_history: int,
        obs_mode: Literal["E", "C", "EC"],
        workspace_low: _ArrayLike,
        workspace_high: _ArrayLike,
        ik_tol_pos_m: float = 1e-5,
        ik_tol_rot_rad: float = 1e-5,
        ik_max_iters: int = 100,
        ik_max_seeds: int = 10,
        history_stride: int = 1,
    ) -> ArmStack: ...
    @property
    def n_arms(self) -> int:
        """Number of arms."""
    @property
    def obs_history(self) -> int:
        """Window length T_obs."""
    @property
    def obs_mode(self) -> Literal["E", "C", "EC"]:
        """Observation mode."""
    @property
    def state_dim(self) -> int:
        """Length of ``state``: ``obs_history * 7 * n_arms * (2 if obs_mode == "EC" else 1)``."""
    @property
    def workspace_low(self) -> _F64:
        """Workspace lower bounds ``(7 * n_arms,)``, a copy."""
    @property
    def workspace_high(self) -> _F64:
        """Workspace upper bounds ``(7 * n_arms,)``, a copy."""
    def reset(self, q: _ArrayLike, grip: _ArrayLike) -> None:
        """Start an episode from measured joints ``q`` ``(6 * n_arms,)`` and gripper widths
        ``grip`` ``(n_arms,)``: E = FK(q), C = E, the whole history filled with (E, C), IK warm
        start q. Must be called before :meth:`command` / :meth:`observe` (else CoreError)."""
    def command(self, action: _ArrayLike) -> StackCommand:
        """Apply a command ``action`` ``(7 * n_arms,)``.

        Wraps roll/pitch/yaw to ``(-pi, pi]``, clips every component into the workspace box,
        solves IK per arm warm-started from the previous solution, and stores the clipped pose
        as the current command C. On error nothing changes.

        Returns:
            A :class:`StackCommand`: ``joint_targets`` ``(6 * n_arms,)``, ``gripper_targets``
            ``(n_arms,)``, ``clipped`` (True if clipping moved any component by more than
            1e-12; wrapping alone does not count) and ``ik_converged`` (True if IK met its
            tolerances for every arm; otherwise the joint targets are the best effort, inside
            the joint limits).

        Raises:
            ShapeError: wrong length (e.g. "action: expected 7 values (7 per arm x 1 arm),
                got 6").
            NonFiniteError: NaN or inf (the message names the index, arm and component).
        """
    def observe(self, q: _ArrayLike, grip: _ArrayLike) -> Observation:
        """Record measured joints ``q`` ``(6 * n_arms,)`` and gripper widths ``grip``
        ``(n_arms,)``: E = FK(q) plus grip per arm, the mismatch C ⊖ E, and push (E, C) into the
        history. Returns fresh arrays (see :class:`Observation`)."""
    def set_joint_velocity_limits(self, limits: _ArrayLike, dt: float) -> None:
        """Rate-limit the joint targets as the ARX controller does: each :meth:`command` moves
        joint j's target by at most ``limits[j] * dt`` (``limits``: rad/s, 6 per arm, positive;
        ``dt``: the command period, s). The IK warm start stays the IK solution."""
    @property
    def history_stride(self) -> int:
        """Observations between the rows of the history window (``history_stride``)."""
    def copy(self) -> ArmStack:
        """An independent copy (chains, IK warm starts, current C and E, history window)."""
    def __copy__(self) -> ArmStack: ...
    def __deepcopy__(self, _memo: object) -> ArmStack: ...
    def current(self) -> Observation:
        """The observation of the current state (after :meth:`reset` or the last observe),
        recording nothing: fresh arrays, as :meth:`observe` returns."""
    def set_qpos_layout(self, joints: Sequence[int], fingers: Sequence[int]) -> None:
        """Declare where the measurement sits in the simulator's position vector: ``joints``
        holds 6 indices per arm, ``fingers`` 2 per arm (the width is their sum)."""
    def set_encoder_resolution(self, step: float) -> None:
        """The arm joints' encoder quantisation step (rad, finite, >= 0; 0: exact): the
        ``*_qpos`` methods read each joint as ``round_half_even(q / step) * step + noise``.
        Raises CoreError for a negative or non-finite step."""
    @property
    def encoder_resolution(self) -> float:
        """The arm joints' encoder quantisation step (rad)."""
    def reset_qpos(self, qpos: _ArrayLike, noise: _ArrayLike | None = None) -> None:
        """:meth:`reset` reading ``q`` (as the encoders do, plus ``noise``: 6 per arm) and the
        gripper widths (each the sum of the arm's two finger slides) out of ``qpos`` through
        :meth:`set_qpos_layout`."""
    def observe_qpos(self, qpos: _ArrayLike, noise: _ArrayLike | None = None) -> Observation:
        """:meth:`observe` reading ``q`` (as the encoders do, plus ``noise``: 6 per arm) and
        the gripper widths straight out of ``qpos`` (MuJoCo's ``data.qpos``) through
        :meth:`set_qpos_layout`. Raises CoreError without a layout, ShapeError when ``qpos`` is
        too short or ``noise`` has the wrong length, NonFiniteError for NaN."""

@final
class ArmStackBatch:
    """One :class:`ArmStack` per environment, stepped in one call each side of the physics
    (the vector env's robot stack). Environment ``i`` behaves bit for bit like a single stack
    given row ``i`` of every input. Errors name the environment (``env 3: ...``) and change
    nothing in any environment."""

    def __new__(cls, template: ArmStack, n: int) -> ArmStackBatch:
        """``n >= 1`` copies of ``template`` (with its qpos layout set)."""
    def __len__(self) -> int: ...
    @property
    def n_arms(self) -> int: ...
    @property
    def obs_history(self) -> int: ...
    @property
    def obs_mode(self) -> str: ...
    @property
    def state_dim(self) -> int: ...
    def reset(self, i: int, q: _ArrayLike, grip: _ArrayLike) -> None:
        """Start environment ``i``'s episode (see :meth:`ArmStack.reset`)."""
    def get(self, i: int) -> ArmStack:
        """A copy of environment ``i``'s stack."""
    def set(self, i: int, stack: ArmStack) -> None:
        """Replace environment ``i``'s stack with a copy of ``stack`` (same arms, mode and
        history)."""
    def command(self, actions: _ArrayLike) -> StackCommand:
        """Commands ``(n, 7 n_arms)`` -> a :class:`StackCommand` of joint targets
        ``(n, 6 n_arms)``, gripper targets ``(n, n_arms)``, clipped ``(n,)`` and ik_converged
        ``(n,)``."""
    def observe_qpos(self, qpos: _ArrayLike, noise: _ArrayLike | None = None) -> dict[str, _F64]:
        """Record every environment's measurement from ``qpos`` ``(n, nq)``, the arm joints as
        the encoders read them (plus ``noise`` ``(n, 6 n_arms)``); returns the keys of
        :class:`Observation`, each with a leading ``n`` axis."""
    def current(self) -> dict[str, _F64]:
        """The batched observation of the current state, recording nothing."""

@final
class TaskHooks:
    """One task's compiled hooks (``rust/tasks/``): the mechanisms, the evaluation, the task
    state, the TCP wrench and the reward of one tick, over one simulation or N at once. Both
    envs call :meth:`tick` once per step. Built by :meth:`ec2c_gym.tasks.Task.bind`."""

    def __new__(cls, kind: str, config: Mapping[str, float | Sequence[float]]) -> TaskHooks:
        """The hooks of ``kind`` (``plug``, ``conveyor``, ``microwave``, ``toss``, ``wipe`` or
        ``fixture``) from its ids and constants by name; every name must be used (a misspelt
        or missing one raises :class:`CoreError`). Besides the kind's own names: the arms'
        (``ec2c_gym.tasks.base.arms_config``) and the task state's view, ``view_cameras``,
        ``view_slots`` and ``view_kinds`` (``ec2c_gym.tasks.perception``). Pickling rebuilds
        them from both."""
    FIELDS: ClassVar[list[str]]
    """The MjData fields :meth:`tick` reads, in the order it takes them."""
    KINDS: ClassVar[list[str]]
    """The task kinds the hooks know (the registry's tasks and the test fixture)."""
    def __reduce__(self) -> tuple[type[TaskHooks], tuple[str, dict[str, list[float]]]]: ...
    @property
    def kind(self) -> str: ...
    @property
    def stage_names(self) -> list[str]: ...
    @property
    def term_names(self) -> list[str]: ...
    @property
    def measure_names(self) -> list[str]: ...
    @property
    def state_dim(self) -> int: ...
    @property
    def n_arms(self) -> int: ...
    @property
    def n_cameras(self) -> int:
        """The cameras of the task state's view (one calibration error each)."""
    def layout(self) -> dict[str, list[tuple[str, int, int, str]]]:
        """``{"params": [...], "live": [...]}``: each record field as ``(name, offset, length,
        kind)``, kind ``f`` (real), ``b`` (flag, 0 or 1) or ``i`` (whole number)."""
    def tick(
        self,
        fields: tuple[_F64, ...],
        eq_active: npt.NDArray[Any],
        params: _F64,
        live: _F64,
        *,
        ids: npt.NDArray[np.int64] | None,
        update: bool,
        weights: Sequence[float],
        noise: _F64,
        ticks: npt.NDArray[np.int64],
        calibration: _F64,
    ) -> TickResult:
        """One tick of environments ``ids`` (strictly increasing; None: all).

        ``fields``: the MjData fields ``qpos, qvel, xpos, xmat, site_xpos, geom_xpos,
        geom_xmat, sensordata, cam_xpos, cam_xmat``, each with a leading N axis and
        C-contiguous rows (a ``mujoco.batch`` view or an MjData field's ``[None]``);
        ``eq_active`` (N, neq), written where a latch changes; ``params`` and ``live`` (N, ...)
        or, with N = 1, 1-D. The task state as its cameras see it (``rust/tasks/perception.rs``):
        ``calibration`` (N, n_cameras, 6), each camera's per-episode error (rotation, rad, then
        translation, m, in the camera frame), applied at the cameras' current poses; then row
        ``ticks[i] % T`` of the jitter table ``noise`` (N, T, state_dim), ``ticks`` (N,), added
        to every entry but the exact ones. With ``update`` the mechanisms run first (they write
        ``live`` and ``eq_active``).

        Returns ``(reward (N,), weighted terms (K, N), stages (S, N), success (N,), failed
        (N,), measures (N, M), task state (N, D), TCP wrench (N, 6 n_arms))``, zero outside
        ``ids``; the terms and stages are term-major (one row per term or stage). Raises
        :class:`ShapeError` / :class:`CoreError` before writing anything."""

@final
class InferencePrefix:
    """What :meth:`ChunkExecutor.begin_inference` hands the policy, by name (read-only)."""

    @property
    def prefix(self) -> _F64:
        """The committed prefix ``(H, D)``, the current command past it."""
    @property
    def mask(self) -> _F64:
        """1.0 on the committed rows, 0.0 after ``(H,)``."""

@final
class TickResult:
    """What :meth:`TaskHooks.tick` computed, by name (read-only; built only by ``tick``). Rows
    outside ``ids`` are 0; the terms and stages are term-major (one row per term or stage)."""

    @property
    def reward(self) -> _F64:
        """The weighted reward ``(N,)``."""
    @property
    def weighted(self) -> _F64:
        """The weighted reward terms ``(K, N)``."""
    @property
    def stages(self) -> npt.NDArray[np.bool_]:
        """The stage flags ``(S, N)``."""
    @property
    def success(self) -> npt.NDArray[np.bool_]:
        """Success ``(N,)``."""
    @property
    def failed(self) -> npt.NDArray[np.bool_]:
        """Failure ``(N,)``."""
    @property
    def measures(self) -> _F64:
        """The task's measures ``(N, M)``."""
    @property
    def state(self) -> _F64:
        """The task state as its cameras see it this tick ``(N, D)``."""
    @property
    def wrench(self) -> _F64:
        """The TCP wrench of every arm in its base frame ``(N, 6 n_arms)``."""

def pose_mismatch(c: _ArrayLike, e: _ArrayLike) -> _F64:
    """Mismatch ``c ⊖ e`` ``(7,)`` of two 7-D poses (see the module docstring)."""

def apply_pose_delta(poses: _ArrayLike, deltas: _ArrayLike) -> _F64:
    """Poses moved by relative commands, row by row (``(7 k,)`` or ``(n, 7 k)``, one shape):
    translation added in the base frame, the rotation vector ``deltas[3:6]`` turned in the tool
    frame (``R = R_pose exp(d)``), gripper width added. Raises ShapeError, NonFiniteError."""

def pose_delta(poses: _ArrayLike, targets: _ArrayLike) -> _F64:
    """The relative commands that take ``poses`` to ``targets`` (the inverse of
    :func:`apply_pose_delta`), row by row: position difference in the base frame, the rotation
    vector of ``R_pose^T R_target`` (tool frame), width difference. Raises ShapeError,
    NonFiniteError."""

def wrap_angle(x: float) -> float:
    """Wrap an angle to ``(-pi, pi]``. Raises NonFiniteError for NaN or inf."""

# ---------------------------------------------------------------------------------------------
# Action-chunk execution under inference latency (rust/chunking.rs, rust/latency.rs)
# ---------------------------------------------------------------------------------------------

@final
class ChunkExecutor:
    """Executes action chunks of ``horizon`` model steps under inference latency.

    One state machine, policy-agnostic, for ``dim``-dimensional commands (7 per arm). Time is
    counted in control ticks from 0 after :meth:`reset`; :attr:`now` is the tick whose command
    the next :meth:`tick` returns. Per control tick:

    1. if :meth:`needs_inference`: take this tick's observation, call
       ``prefix, mask = begin_inference(d)`` with this inference's latency ``d`` in control ticks
       (see :func:`latency_to_ticks`), run the policy and pass its chunk to
       :meth:`deliver_chunk` (at once, or on any later tick before ``t0 + d``; ``t0`` is the
       tick of ``begin_inference``);
    2. ``command = tick()`` and send it.

    The protocol is strict (:class:`CoreError`): ``tick`` while an inference is due,
    ``begin_inference`` when none is due, ``deliver_chunk`` with nothing awaiting a chunk, or a
    chunk not delivered by ``t0 + d``. Before the first chunk takes effect, and at any tick no
    chunk covers, the robot holds its last command (after reset: ``initial_command``).

    **Interpolation** (every mode): a chunk ``c_0 .. c_{H-1}`` spans ``H * interp`` ticks; tick
    ``tau = j * interp + r`` of model step ``j`` is ``(1 - w) * c_{j-1} + w * c_j`` with
    ``w = (r + 1) / interp``, and ``c_{-1}`` is the command being executed when the inference
    began (the last command sent before ``t0``). Model step ``j`` is thus reached exactly at the
    end of its ``interp`` ticks (``tau = (j + 1) * interp - 1``). Components are interpolated as
    plain numbers: keep angles continuous within a chunk.

    **Modes** (``H`` = horizon, ``E`` = exec_horizon, ``k`` = interp, ``d`` = latency ticks):

    * ``"sync"``: the robot holds its last command for ``d`` ticks, then runs the chunk from its
      model step 0 (interpolated from the held command); after ``E * k`` ticks of it the next
      inference starts (period ``E * k + d``). Any ``d`` is accepted.
    * ``"naive_async"``: inferences start every ``E * k`` ticks; the robot keeps executing the
      old buffer, and the new chunk (its time line starting at ``t0``) replaces it from tick
      ``t0 + d``: its first ``d`` ticks are discarded.
    * ``"inpaint"``: as naive async; ``begin_inference`` returns the committed prefix on the new
      chunk's model-step grid (as the paper's appendix B for Diffusion Policy): ``n_c =
      ceil(d / k)`` committed model steps, row ``j < n_c`` = the old buffer's command at tick
      ``t0 + (j + 1) * k - 1`` (where the new chunk's model step ``j`` lands), the other rows
      padded with row ``n_c - 1`` (the current command if ``n_c == 0``), mask 1.0 on the first
      ``n_c`` rows, 0.0 elsewhere. On delivery the generated rows ``< n_c`` are discarded and
      replaced by the committed ones, so the old buffer runs exactly up to tick
      ``t0 + n_c * k - 1`` and model step ``n_c`` is interpolated from the last committed step.
    * ``"temporal_ensemble"`` (ACT): an inference every model step (``exec_horizon`` must be 1;
      ``None`` picks it). A chunk begun at ``t0`` covers ticks ``t0 .. t0 + H*k - 1`` and is
      usable from ``t0 + d`` (inferences overlap when ``d > k``). Each tick's command is the
      mean of all usable chunks covering it weighted ``exp(-ensemble_m * i)``, ``i = 0`` for the
      oldest (weighted most).

    ``"naive_async"`` returns the same prefix and mask as ``"inpaint"`` (unused); ``"sync"`` and
    ``"temporal_ensemble"`` return the current command repeated and an all-zero mask.

    **Latency limits** (:attr:`max_latency_ticks`; a larger ``d`` raises :class:`CoreError` and
    changes nothing): async modes ``min(E, H - E) * k`` (what is left of the old buffer, and one
    inference at a time; 45 ticks = 0.75 s with the paper's 30 / 15 / 3 at 60 Hz);
    temporal ensembling ``(H - 1) * k``; sync unbounded.

    Args:
        dim: command dimension D (1 .. 128).
        horizon: H, model steps per chunk (1 .. 512); the paper's 30.
        exec_horizon: E, model steps executed per chunk before the next inference (1 .. H);
            ``None``: 15, or 1 for ``"temporal_ensemble"`` (the only value it accepts).
        interp: k, control ticks per model step (1 .. 1000); the paper's 3 (20 Hz policy,
            60 Hz control).
        mode: ``"sync"``, ``"naive_async"``, ``"temporal_ensemble"`` or ``"inpaint"``.
        ensemble_m: temporal-ensembling coefficient m (finite, >= 0; ACT's 0.01).

    Raises:
        CoreError: an invalid parameter (the message names it).
    """

    def __new__(
        cls,
        dim: int,
        horizon: int = 30,
        exec_horizon: int | None = None,
        interp: int = 3,
        mode: Literal["sync", "naive_async", "temporal_ensemble", "inpaint"] = "inpaint",
        ensemble_m: float = 0.01,
    ) -> ChunkExecutor: ...
    @property
    def dim(self) -> int:
        """Command dimension D."""
    @property
    def horizon(self) -> int:
        """H: model steps per chunk."""
    @property
    def exec_horizon(self) -> int:
        """E: model steps executed per chunk before the next inference."""
    @property
    def interp(self) -> int:
        """k: control ticks per model step."""
    @property
    def mode(self) -> Literal["sync", "naive_async", "temporal_ensemble", "inpaint"]:
        """The mode."""
    @property
    def ensemble_m(self) -> float:
        """Temporal-ensembling coefficient m."""
    @property
    def max_latency_ticks(self) -> int | None:
        """Largest accepted latency in control ticks (``None``: unbounded, sync)."""
    @property
    def now(self) -> int:
        """The tick whose command the next :meth:`tick` returns (= ticks emitted)."""
    @property
    def n_inferences(self) -> int:
        """Inferences begun since the last reset."""
    @property
    def awaiting_chunk(self) -> bool:
        """Whether an inference has begun whose chunk has not been delivered."""
    @property
    def last_command(self) -> _F64:
        """The last command sent ``(D,)`` (the initial command right after reset), a copy."""
    def reset(self, initial_command: _ArrayLike) -> None:
        """Start an episode holding ``initial_command`` ``(D,)`` (finite); forgets every chunk.
        The first inference is due at tick 0."""
    def needs_inference(self) -> bool:
        """True at the ticks where a new inference starts (call :meth:`begin_inference` before
        :meth:`tick`)."""
    def begin_inference(self, latency_ticks: int) -> InferencePrefix:
        """Start the inference due at this tick with a latency of ``latency_ticks`` control
        ticks (>= 0, at most :attr:`max_latency_ticks`).

        Returns:
            An :class:`InferencePrefix`: the committed ``prefix`` ``(H, D)`` and its validity
            ``mask`` ``(H,)`` (1.0 committed model step, 0.0 padding), fresh arrays; see the
            class docstring.
        """
    def deliver_chunk(self, chunk: _ArrayLike) -> None:
        """Deliver the chunk ``(H, D)`` of the oldest inference awaiting one; it takes effect
        at ``t0 + latency`` whatever the tick of delivery. On error nothing changes.

        Raises:
            ShapeError: not of shape ``(H, D)``.
            NonFiniteError: NaN or inf (the message names the row and column).
            CoreError: no inference is awaiting a chunk.
        """
    def tick(self) -> _F64:
        """The command ``(D,)`` to send at this control tick (a fresh array); advances
        :attr:`now` by one. Raises CoreError if an inference is due or a due chunk is missing
        (then the clock does not move)."""

@final
class LatencyModel:
    """Per-inference latency in seconds: fixed, or drawn from a distribution with its own
    seeded generator (SplitMix64), so runs replay exactly; it never reads the clock.

    Build one with :meth:`fixed`, :meth:`uniform`, :meth:`normal` or :meth:`lognormal` (there
    is no constructor: ``LatencyModel()`` raises TypeError). All
    parameters are seconds (finite; bounds ``0 <= lo <= hi``). Clipping sets values outside
    ``[lo, hi]`` to the nearer bound (no redraw: every sample costs the same draws). Latencies
    become control ticks with :func:`latency_to_ticks` (ceil).

    Every constructor takes a ``seed`` (an integer in ``[0, 2**64)``, else CoreError) that
    defaults to 0.

    Raises:
        CoreError, NonFiniteError: invalid parameters.
    """

    # The seed defaults are 0; they are stubbed as ``...`` because that is what the compiled
    # signatures show (PyO3 renders the ``Seed(0)`` default as ``...``), so stubtest can match.
    @staticmethod
    def fixed(seconds: float, seed: int = ...) -> LatencyModel:
        """Always ``seconds`` (draws no random numbers)."""
    @staticmethod
    def uniform(lo: float, hi: float, seed: int = ...) -> LatencyModel:
        """Uniform on ``[lo, hi)`` (``lo`` if equal)."""
    @staticmethod
    def normal(mean: float, std: float, lo: float, hi: float, seed: int = ...) -> LatencyModel:
        """Gaussian ``mean + std * z`` (Box-Muller) clipped into ``[lo, hi]``."""
    @staticmethod
    def lognormal(
        median: float, sigma: float, lo: float, hi: float, seed: int = ...
    ) -> LatencyModel:
        """``median * exp(sigma * z)`` (``median > 0``) clipped into ``[lo, hi]``:
        right-skewed like real inference times."""
    @property
    def kind(self) -> Literal["fixed", "uniform", "normal", "lognormal"]:
        """The distribution."""
    @property
    def params(self) -> list[float]:
        """Its parameters in constructor order (without the seed)."""
    @property
    def seed(self) -> int:
        """The seed of construction or of the last :meth:`reseed`."""
    def sample(self) -> float:
        """The next latency in seconds (>= 0)."""
    def sample_ticks(self, dt: float) -> int:
        """The next latency in control ticks of ``dt`` seconds (:func:`latency_to_ticks`)."""
    def reseed(self, seed: int) -> None:
        """Restart the generator from ``seed`` (the same seed replays the same latencies)."""
    def copy(self) -> LatencyModel:
        """An independent copy (same distribution, seed and generator state)."""
    def __copy__(self) -> LatencyModel: ...

def latency_to_ticks(seconds: float, dt: float) -> int:
    """Latency ``seconds`` as control ticks of ``dt`` seconds: ``ceil(seconds / dt)`` (the
    paper's ``d = ceil(delta / dt)``), a quotient within 1e-9 (relative) of an integer counting
    as that integer, so 0.2 s at 60 Hz is 12 ticks, 0.201 s is 13. Raises CoreError /
    NonFiniteError for negative or non-finite values or a non-positive ``dt``."""
