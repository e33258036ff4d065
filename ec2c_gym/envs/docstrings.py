"""The env docstrings' facts, written from the task: :func:`documented` applies them to a class.

An env class's own docstring holds the prose (Description, what the numbers mean, Starting
State...); :func:`documented` adds what the classes hold as data, so that it cannot drift: the
action size, the observation's shapes and the task state's entries (``Task.task_state_layout``,
the camera of each from ``Task.state_kinds``), the reward terms with their weights
(``Task.reward_weights``; each term's value per step from the env's ``reward_doc``), the
stages (``Task.stage_names``; their meaning from ``stage_doc``), the time limit and the task's
keywords with their defaults. ``tests/test_docstrings.py`` reads the facts back from every
registered env's docstring and compares them with the env.
"""

from __future__ import annotations

import inspect
import textwrap
from collections.abc import Sequence
from typing import Any, TypeVar

from ec2c_gym.envs.base import EC2CEnv
from ec2c_gym.robot.constants import POSE_DIM
from ec2c_gym.tasks.base import Task
from ec2c_gym.tasks.perception import KINDS, parse_view

#: The sections of an env docstring, in order.
SECTIONS = (
    "Description",
    "Action Space",
    "Observation Space",
    "Rewards",
    "Starting State",
    "Episode End",
    "Stages",
    "Arguments",
    "Hidden Variation",
    "Version History",
)
#: The width of a docstring's lines after their four spaces of indentation.
WIDTH = 92

_E = TypeVar("_E", bound="type[EC2CEnv]")
#: The prose docstring of each documented class (a subclass without its own inherits it).
_PROSE: dict[type, str] = {}


def documented(cls: _E) -> _E:
    """Write ``cls.__doc__`` from its prose docstring (or its documented base's) and its
    ``task_class``; ValueError naming the class if the prose has a section not in
    :data:`SECTIONS` or the descriptions miss or add a term or a stage."""
    own = cls.__dict__.get("__doc__")
    if own is None:
        own = next(_PROSE[base] for base in cls.__mro__[1:] if base in _PROSE)
    _PROSE[cls] = own
    summary, prose = split_sections(cls.__name__, own)
    facts = {
        "Action Space": (action_text(cls.task_class), ""),
        "Observation Space": (observation_text(cls.task_class), state_table(cls.task_class)),
        "Rewards": (rewards_text(cls), ""),
        "Episode End": ("", time_limit_text(cls.task_class)),
        "Stages": (stages_text(cls), ""),
        "Arguments": (arguments_text(cls.task_class), ""),
    }
    parts = [summary]
    for name in SECTIONS:
        head, tail = facts.get(name, ("", ""))
        body = [p for p in (head, prose.get(name, ""), tail) if p]
        if body:
            parts.append(f"## {name}\n" + "\n\n".join(body))
    cls.__doc__ = textwrap.indent("\n\n".join(parts), "    ").lstrip() + "\n"
    return cls


def split_sections(owner: str, doc: str) -> tuple[str, dict[str, str]]:
    """A docstring's summary and its ``## <name>`` sections' bodies, dedented."""
    chunks = ("\n" + inspect.cleandoc(doc)).split("\n## ")
    sections: dict[str, str] = {}
    for chunk in chunks[1:]:
        name, _, body = chunk.partition("\n")
        name = name.strip()
        if name not in SECTIONS or name in sections:
            known = ", ".join(SECTIONS)
            raise ValueError(f"{owner}'s docstring: section {name!r} (known: {known})")
        sections[name] = textwrap.dedent(body).strip()
    return chunks[0].strip(), sections


def fill(text: str, first: str = "", rest: str = "") -> str:
    """``text`` wrapped to :data:`WIDTH` (lines led by ``first``, then ``rest``), never inside
    a double-backquoted literal."""
    parts = text.split("``")
    kept = "``".join(p.replace(" ", "\0") if i % 2 else p for i, p in enumerate(parts))
    wrapped = textwrap.fill(
        kept,
        WIDTH,
        initial_indent=first,
        subsequent_indent=rest,
        break_on_hyphens=False,
        break_long_words=False,
    )
    return wrapped.replace("\0", " ")


def arm_names(task: type[Task]) -> list[str]:
    return [p.rstrip("/") for p in task.arm_prefixes]


def action_text(task: type[Task]) -> str:
    n = len(task.arm_prefixes) * POSE_DIM
    pose = "``[x, y, z, roll, pitch, yaw, gripper_width]`` (m, rad, m)"
    if len(task.arm_prefixes) == 1:
        where = f"the commanded TCP pose {pose} in the arm's base frame"
    else:
        arms = ", ".join(arm_names(task))
        where = f"``[{arms}]``, each the commanded TCP pose {pose} in that arm's own base frame"
    return fill(f"``Box({n},)`` float64: {where}.")


def observation_text(task: type[Task]) -> str:
    n = len(task.arm_prefixes) * POSE_DIM
    per_arm = "" if len(task.arm_prefixes) == 1 else f", {POSE_DIM} per arm in action order"
    return fill(
        f"A ``Dict``: ``execution`` and/or ``command`` (``(obs_history, {n})`` float64{per_arm},"
        " as ``obs_mode`` selects), ``state`` (the window flattened per tick in the paper's order"
        f" ``[E, C]``), ``task_state`` (``({task.task_state_dim},)`` float64, with"
        " ``task_state=True``; its entries below) and, with ``cameras``, ``images`` (a"
        " uint8 RGB frame ``(H, W, 3)`` per camera, ``image_size=(H, W)``)."
    )


def state_table(task: type[Task]) -> str:
    """The task state's entries: the slots of ``Task.task_state_layout``, each with the camera
    that sees it and its kind (:data:`ec2c_gym.tasks.perception.KINDS`)."""
    view = parse_view(task.state_kinds, task.task_state_dim)
    rows = []
    for name, at in task.state_slices.items():
        kinds = set(view.kinds[at])
        cameras = {view.cameras[s] for s in view.slots[at]}
        if len(kinds) != 1 or len(cameras) != 1:
            raise ValueError(f"{task.__name__}: slot {name!r} mixes kinds or cameras")
        (kind,), (camera,) = kinds, cameras
        entries = f"{at.start}" if at.stop - at.start == 1 else f"{at.start}-{at.stop - 1}"
        seen = "exact" if kind == "x" else camera
        rows.append((entries, f"``{name}``", seen, KINDS[kind][1]))
    intro = fill(
        f"``task_state`` ({task.task_state_dim},), by entry (the cameras' errors: "
        "``ec2c_gym.tasks.perception``):"
    )
    return intro + "\n\n" + table(("entries", "slot", "seen by", "kind"), rows)


def rewards_text(cls: type[EC2CEnv]) -> str:
    weights = cls.task_class.reward_weights
    values = described(cls, "reward_doc", tuple(weights))
    intro = fill(
        "The sum of the weighted terms below; weights, ``sparse_reward`` and the"
        ' ``info["reward_<term>"]`` entries as :mod:`ec2c_gym.tasks.reward` describes.'
        " ``closeness(d, s) = 1 - tanh(d / s)``."
    )
    rows = [(term, f"{w:g}", values[term]) for term, w in weights.items()]
    return intro + "\n\n" + table(("term", "weight", "value per step"), rows)


def stages_text(cls: type[EC2CEnv]) -> str:
    names = cls.task_class.stage_names
    meaning = described(cls, "stage_doc", names)
    items = [fill(f"``{s}``: {meaning[s]}", "* ", "  ") for s in names]
    return '``info["stages"]``, in this order:\n\n' + "\n".join(items)


def time_limit_text(task: type[Task]) -> str:
    return fill(
        f"Truncated after {task.episode_s:g} s ({task.episode_steps()} steps, the registered"
        " ``max_episode_steps``) or when the physics becomes unstable"
        ' (``info["physics_unstable"]``).'
    )


def arguments_text(task: type[Task]) -> str:
    env_keys = [
        p.name
        for p in inspect.signature(EC2CEnv.__init__).parameters.values()
        if p.kind is inspect.Parameter.KEYWORD_ONLY
    ]
    names = ", ".join(f"``{k}``" for k in env_keys)
    own = ", ".join(f"``{k}={literal(v)}``" for k, v in task_keywords(task).items())
    text = f"The keywords of every EC2C env ({names}; defaults and meaning: ``docs/envs.md``)"
    return fill(text + (f", and the task's own, with their defaults: {own}." if own else "."))


def task_keywords(task: type[Task]) -> dict[str, Any]:
    """The task's keyword arguments that have a default, with it."""
    out: dict[str, Any] = {}
    for cls in task.__mro__:
        if "__init__" in cls.__dict__ and cls is not object:
            for p in inspect.signature(cls.__dict__["__init__"]).parameters.values():
                if p.default is not inspect.Parameter.empty:
                    out.setdefault(p.name, p.default)
    return out


def literal(value: Any) -> str:
    return f'"{value}"' if isinstance(value, str) else repr(value)


def described(cls: type, attr: str, names: tuple[str, ...]) -> dict[str, str]:
    """The env's ``attr`` descriptions, one per name (ValueError naming what is missing or
    extra)."""
    given = getattr(cls, attr, None)
    if not isinstance(given, dict) or set(given) != set(names):
        have = set(given) if isinstance(given, dict) else set()
        raise ValueError(
            f"{cls.__name__}.{attr} must describe exactly {list(names)}: missing "
            f"{sorted(set(names) - have)}, extra {sorted(have - set(names))}"
        )
    return given


def table(header: tuple[str, ...], rows: Sequence[tuple[str, ...]]) -> str:
    """An RST simple table whose last column wraps (a blank first cell continues a row)."""
    widths = [max(len(r[i]) for r in (header, *rows)) for i in range(len(header) - 1)]
    last = max(24, WIDTH - sum(w + 2 for w in widths))
    wrapped = [textwrap.wrap(r[-1], last, break_on_hyphens=False) or [""] for r in rows]
    widths.append(max(len(line) for w in wrapped for line in (*w, header[-1])))
    rule = "  ".join("=" * w for w in widths)

    def line(cells: tuple[str, ...]) -> str:
        return "  ".join(c.ljust(w) for c, w in zip(cells, widths, strict=True)).rstrip()

    out = [rule, line(header), rule]
    for row, wrap in zip(rows, wrapped, strict=True):
        out.append(line((*row[:-1], wrap[0])))
        out += [line(("",) * (len(row) - 1) + (more,)) for more in wrap[1:]]
    out.append(rule)
    return "\n".join(out)


__all__ = ["SECTIONS", "documented", "split_sections"]
