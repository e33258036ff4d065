"""Hidden contact variation: the per-episode physics that decides contact and that no camera sees.

A task declares its :class:`Hidden` parameters (``Task.hidden``); every arm adds its servo's
(:data:`ARM_HIDDEN`). The env's ``contact_variation`` ``s`` (0 none, 1 the default, 2 twice the
ranges; a reset option too) scales them all: at reset each parameter draws ``u`` uniformly in its
``[low, high]`` and the episode runs with ``nominal * (1 + s u)`` (law ``"scale"``) or
``nominal + s u`` (``"offset"``), written from the scene's nominal values, so nothing compounds.
The draws come after every other draw of the reset and only where ``s > 0``: ``s = 0`` leaves each
seed's episode as it was, and a seed draws the same ``u`` at every ``s``, so a sweep over ``s``
compares like with like. Nothing of it enters the observation: the env's state carries it
(:class:`HiddenDraw`), ``env.hidden_params`` names it and a recording's metadata keeps it. The
ranges and their physical reasons are the task modules' ``HIDDEN`` tables (``docs/hidden.md``).
"""

from __future__ import annotations

import dataclasses
import math
import textwrap
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from ec2c_gym.robot.checks import check_number
from ec2c_gym.robot.config import ControllerConfig

if TYPE_CHECKING:
    import mujoco

    from ec2c_gym.robot.arm import Arm

#: Largest ``contact_variation``: at 2 a +-25 % range reaches +-50 %; beyond, frictions and
#: stiffnesses would approach zero, which no real part does.
MAX_VARIATION = 2.0

#: How a model field's index is found from an element's name, per field.
_ELEMENTS: dict[str, tuple[str, str | None]] = {
    "geom_friction": ("geom", None),
    "geom_pos": ("geom", None),
    "geom_solref": ("geom", None),
    "jnt_stiffness": ("joint", None),
    "qpos_spring": ("joint", "qposadr"),
    "dof_damping": ("joint", "dofadr"),
    "body_mass": ("body", None),
}
#: The controller settings an arm's parameters vary (:data:`ARM_HIDDEN`).
_ARM_FIELDS = ("gain_scale", "gravcomp_scale")
#: Model fields an episode's draw may write (the vector env gives them per-simulation values;
#: masses go through the scene's mass rule, with their inertia).
MODEL_FIELDS = tuple(f for f in _ELEMENTS if f != "body_mass")


@dataclass(frozen=True)
class Hidden:
    """One hidden parameter: what it varies, by how much at ``contact_variation`` 1, and why."""

    name: str
    #: An MjModel field of :data:`_ELEMENTS`, or a ``ControllerConfig`` field for an arm's.
    field: str
    #: Names of the elements (geoms, joints, bodies) that share one draw; () for an arm's.
    targets: tuple[str, ...]
    #: ``"scale"``: nominal * (1 + s u); ``"offset"``: nominal + s u (in ``unit``).
    law: Literal["scale", "offset"]
    low: float
    high: float
    #: Column of a 2-D field (friction 0 = sliding, solref 0 = time constant, pos 2 = z).
    column: int = 0
    unit: str = ""
    reason: str = ""

    def __post_init__(self) -> None:
        if self.field not in _ELEMENTS and self.field not in _ARM_FIELDS:
            raise ValueError(f"{self.name}: {self.field!r} is not a field hidden variation writes")
        if not self.low <= self.high:
            raise ValueError(f"{self.name}: low {self.low} above high {self.high}")


#: Every arm's servo, one draw per arm.
ARM_HIDDEN = (
    Hidden(
        "servo_gain", "gain_scale", (), "scale", -0.15, 0.15,
        reason="A hobby-grade servo's position loop stiffens and softens with supply voltage, "
        "motor temperature and unit-to-unit tuning: about +-15 % of its kp and kv.",
    ),
    Hidden(
        "gravcomp", "gravcomp_scale", (), "offset", -0.05, 0.05, unit="fraction of weight",
        reason="Gravity compensation uses the links' nominal masses; cables, wiring and wear "
        "leave about 5 % of their weight uncompensated or overcompensated.",
    ),
)  # fmt: skip


def check_variation(value: Any, name: str = "contact_variation") -> float:
    """``value`` as a float in [0, :data:`MAX_VARIATION`], or TypeError/ValueError naming it."""
    v = check_number(name, value)
    if not 0.0 <= v <= MAX_VARIATION:
        raise ValueError(f"{name} must be in [0, {MAX_VARIATION:g}], got {v}")
    return v


@dataclass(frozen=True)
class HiddenDraw:
    """One episode's hidden parameters: ``s u`` of each, in :attr:`HiddenModel.names` order."""

    values: tuple[float, ...]


class HiddenModel:
    """A scene's hidden parameters resolved to ids, with their nominal values."""

    def __init__(
        self, task_params: tuple[Hidden, ...], model: mujoco.MjModel, arms: list[Arm]
    ) -> None:
        self.params = task_params
        self.n_arms = len(arms)
        arm_names = [f"{a.prefix}{p.name}" for a in arms for p in ARM_HIDDEN]
        #: Every parameter's name: the task's, then each arm's servo ("left/servo_gain").
        self.names = tuple(p.name for p in task_params) + tuple(arm_names)
        bounds = [(p.low, p.high) for p in task_params] + [
            (p.low, p.high) for _ in arms for p in ARM_HIDDEN
        ]
        self._low, self._high = (np.array(b, dtype=np.float64) for b in zip(*bounds, strict=True))
        self._slots = [self._resolve(p, model) for p in task_params]

    @staticmethod
    def _resolve(p: Hidden, model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
        """The parameter's indices into its field and their nominal values."""
        element, attribute = _ELEMENTS[p.field]
        ids = []
        for name in p.targets:
            try:
                found = getattr(model, element)(name)
            except KeyError:
                raise ValueError(f"{p.name}: the scene has no {element} {name!r}") from None
            ids.append(int(getattr(found, attribute)[0]) if attribute else int(found.id))
        index = np.array(ids, dtype=np.int64)
        values = getattr(model, p.field)
        nominal = values[index] if values.ndim == 1 else values[index, p.column]
        return index, np.array(nominal, dtype=np.float64)

    def draw(self, rng: np.random.Generator, scale: float) -> HiddenDraw | None:
        """An episode's draw (None, and nothing drawn, where ``scale`` is 0)."""
        if scale == 0.0 or not len(self._low):
            return None
        return HiddenDraw(tuple((scale * rng.uniform(self._low, self._high)).tolist()))

    def _value(self, p: Hidden, nominal: np.ndarray | float, x: float) -> Any:
        return nominal * (1.0 + x) if p.law == "scale" else nominal + x

    def apply(self, model: mujoco.MjModel, draw: HiddenDraw | None) -> None:
        """Write the episode's model fields (not masses: :meth:`masses`) from nominal values."""
        values = draw.values if draw is not None else (0.0,) * len(self.names)
        for p, (index, nominal), x in zip(self.params, self._slots, values, strict=False):
            if p.field == "body_mass":
                continue
            field = getattr(model, p.field)
            if field.ndim == 1:
                field[index] = self._value(p, nominal, x)
            else:
                field[index, p.column] = self._value(p, nominal, x)

    def masses(self, draw: HiddenDraw | None) -> dict[int, float]:
        """Body masses (kg, by id) the draw sets, from the scene's masses before any episode."""
        if draw is None:
            return {}
        out: dict[int, float] = {}
        for p, (index, nominal), x in zip(self.params, self._slots, draw.values, strict=False):
            if p.field == "body_mass":
                out.update(zip(index.tolist(), self._value(p, nominal, x).tolist(), strict=True))
        return out

    def arm_controllers(
        self, controller: ControllerConfig, draw: HiddenDraw | None
    ) -> list[ControllerConfig]:
        """Each arm's servo settings: the episode's controller with the arm's draw applied
        (the gravity-compensation fraction clipped to [0, 1])."""
        if draw is None:
            return [controller] * self.n_arms
        per_arm = draw.values[len(self.params) :]
        out = []
        for a in range(self.n_arms):
            changes = {}
            for k, p in enumerate(ARM_HIDDEN):
                x = per_arm[a * len(ARM_HIDDEN) + k]
                value = self._value(p, getattr(controller, p.field), x)
                if p.field == "gravcomp_scale":
                    value = min(max(value, 0.0), 1.0)
                changes[p.field] = value
            out.append(dataclasses.replace(controller, **changes))
        return out

    def draw_of(self, values: dict[str, float]) -> HiddenDraw | None:
        """The draw that sets ``values`` (by name, as :meth:`as_dict` gives them) and leaves
        every other parameter nominal; None where ``values`` is empty. ``ValueError`` for a
        name the scene does not have or a value that is not finite."""
        if not values:
            return None
        unknown = sorted(set(values) - set(self.names))
        if unknown:
            raise ValueError(f"no hidden parameter {unknown[0]!r}; the scene's: {self.names}")
        if not all(math.isfinite(v) for v in values.values()):
            raise ValueError(f"hidden values must be finite, got {values}")
        return HiddenDraw(tuple(float(values.get(n, 0.0)) for n in self.names))

    def as_dict(self, draw: HiddenDraw | None) -> dict[str, float]:
        """The draw by parameter name (``s u``: a fraction for ``"scale"``, the unit else)."""
        values = draw.values if draw is not None else (0.0,) * len(self.names)
        return dict(zip(self.names, values, strict=True))


def _range(p: Hidden) -> str:
    if p.law == "scale":
        return f"x {1 + p.low:.2f} .. {1 + p.high:.2f}"
    return f"{p.low:+g} .. {p.high:+g} {p.unit}".rstrip()


def hidden_section(task_params: tuple[Hidden, ...]) -> str:
    """An env docstring's ``## Hidden Variation``: each parameter, its range at
    ``contact_variation`` 1 and its physical reason (the task's, then every arm's)."""
    lines = [
        "",
        "",
        "    ## Hidden Variation",
        "    Drawn per episode, scaled by ``contact_variation`` (0 none, 1 the default, 2 twice)",
        "    and absent from the observation (``env.hidden_params``; ``ec2c_gym.tasks.hidden``).",
        "    Ranges at 1:",
        "",
    ]
    for p, who in [(p, "") for p in task_params] + [(p, ", each arm") for p in ARM_HIDDEN]:
        entry = f"``{p.name}`` ({_range(p)}{who}): {p.reason}"
        lines.append(textwrap.fill(entry, 96, initial_indent="    * ", subsequent_indent="      "))
    return "\n".join(lines)


def markdown_table(task_params: tuple[Hidden, ...]) -> str:
    """The parameters of a task as a Markdown table (``docs/hidden.md`` holds one per task)."""
    rows = ["| parameter | what it changes | range at 1 | why |", "|---|---|---|---|"]
    for p in task_params:
        targets = ", ".join(f"`{t}`" for t in p.targets) or "each arm"
        what = f"`{p.field}` of {targets}"
        rows.append(f"| `{p.name}` | {what} | {_range(p)} | {p.reason} |")
    return "\n".join(rows)


__all__ = [
    "ARM_HIDDEN",
    "MAX_VARIATION",
    "MODEL_FIELDS",
    "Hidden",
    "HiddenDraw",
    "HiddenModel",
    "check_variation",
    "hidden_section",
    "markdown_table",
]
