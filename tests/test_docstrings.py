"""Every registered env's docstring states what the env holds: the facts read back from the text
(the action and task-state sizes, the task state's slots, the reward weights, the stages, the
time limit, the task's keyword defaults) equal the made env's."""

from __future__ import annotations

import ast
import inspect
import re
from functools import cache
from typing import Any

import gymnasium as gym
import pytest

import ec2c_gym
from ec2c_gym.envs.docstrings import documented
from ec2c_gym.tasks.wipe import WipeEnv, WipeTask

ENTRIES = list(ec2c_gym.REGISTRY.values())
ENV_KEYWORDS = set(inspect.signature(ec2c_gym.EC2CEnv.__init__).parameters)


def section(doc: str, name: str) -> str:
    match = re.search(rf"^\s*## {name}\n(.*?)(?=^\s*## |\Z)", doc, re.MULTILINE | re.DOTALL)
    return match.group(1) if match else ""


def stated(doc: str) -> dict[str, Any]:
    """The facts a docstring states, read from its text wherever they are written."""
    slot_row = r"^\s*(\d+)(?:-(\d+))?\s+``(\w+)``"
    weight_row = r"^\s{4}([a-z_]+)\s+(-?\d+(?:\.\d+)?)\s{2,}\S"
    rows = re.findall(slot_row, section(doc, "Observation Space"), re.M)
    weights = re.findall(weight_row, section(doc, "Rewards"), re.M)
    keywords = re.findall(r"``(\w+)=([^`]+)``", section(doc, "Arguments"))
    return {
        "action": set(re.findall(r"``Box\((\d+),\)`` (\w+)", doc)),
        "task_state": set(re.findall(r"``task_state``\s*\((?:``\()?(\d+)", doc)),
        "layout": [(name, int(last or first) - int(first) + 1) for first, last, name in rows],
        "weights": [(term, float(w)) for term, w in weights],
        "stages": re.findall(r"^\s*\* ``(\w+)``:", section(doc, "Stages"), re.M),
        "time_limit": set(re.findall(r"after (\d+(?:\.\d+)?) s \((\d+) steps", doc)),
        "keywords": {k: ast.literal_eval(v) for k, v in keywords},
    }


@cache
def made(entry: ec2c_gym.EnvEntry) -> dict[str, Any]:
    """The same facts of the env ``gym.make`` builds."""
    env = gym.make(entry.id)
    u, task = env.unwrapped, env.unwrapped.task
    try:
        defaults = entry.keyword_defaults()
        return {
            "action": {(str(u.action_space.shape[0]), u.action_space.dtype.name)},
            "task_state": {str(u.observation_space["task_state"].shape[0])},
            "layout": list(task.task_state_layout),
            "weights": list(task.reward_weights.items()),
            "stages": list(task.stage_names),
            "time_limit": {(f"{task.episode_s:g}", str(env.spec.max_episode_steps))},
            "keywords": {k: v for k, v in defaults.items() if k not in ENV_KEYWORDS},
        }
    finally:
        env.close()


@pytest.mark.parametrize("entry", ENTRIES, ids=[e.id for e in ENTRIES])
def test_the_docstring_states_what_the_env_holds(entry):
    facts = made(entry)
    assert stated(entry.env_class.__doc__) == facts
    assert sum(size for _, size in facts["layout"]) == int(*facts["task_state"])


@pytest.mark.parametrize(
    "pattern, wrong",
    [
        (r"``task_state`` \(``\(\d+", "``task_state`` (``(10"),  # the generated size
        (r"(## Observation Space\n)", r"\1    ``task_state`` (10: hand-written prose).\n"),
        (r"(\n    success\s+)10", r"\g<1>12"),  # a weight in the Rewards table
        (r"\n    \* ``\w+``:[^\n]*", ""),  # a stage left out
        (r"\((\d+) steps", "(901 steps"),
        (r"``Box\(\d+,\)``", "``Box(6,)``"),
        (r"(\n    \d+)-\d+(\s+``tcp``)", r"\1-14\2"),  # a slot's size
    ],
)
def test_a_wrong_number_written_into_a_docstring_is_found(pattern, wrong):
    entry = ENTRIES[0]
    doc, n = re.subn(pattern, wrong, entry.env_class.__doc__, count=1)
    assert n == 1, pattern
    assert stated(doc) != made(entry)


def test_the_docstring_builder_rejects_what_it_cannot_place_or_describe():
    with pytest.raises(ValueError, match="section 'Reward'"):
        documented(type("Bad", (WipeEnv,), {"__doc__": "One line.\n\n    ## Reward\n    x\n"}))
    shift_left_out = {k: v for k, v in WipeEnv.reward_doc.items() if k != "shift"}
    with pytest.raises(ValueError, match=r"reward_doc must describe .*missing \['shift'\]"):
        documented(type("Bad", (WipeEnv,), {"reward_doc": shift_left_out}))
    merged = (("body_pose", 7), *WipeTask.task_state_layout[2:])
    mixed = type("Mixed", (WipeTask,), {"task_state_layout": merged})
    with pytest.raises(ValueError, match="slot 'body_pose' mixes kinds"):
        documented(type("Bad", (WipeEnv,), {"task_class": mixed}))


def test_a_task_declares_its_layout_and_its_size_follows():
    assert WipeTask.task_state_dim == sum(n for _, n in WipeTask.task_state_layout)
    assert WipeTask.state_slices["ink_centroid"] == slice(7, 9)
    with pytest.raises(TypeError, match="declare task_state_layout"):
        type("Sized", (WipeTask,), {"task_state_dim": 13})
    for layout, match in [
        ((("tcp", 0),), "not \\(name, entries >= 1\\)"),
        ((("tcp", 3), ("tcp", 3)), "names 'tcp' twice"),
        ((("not a name", 3),), "not \\(name, entries >= 1\\)"),
    ]:
        with pytest.raises(ValueError, match=match):
            type("Bad", (WipeTask,), {"task_state_layout": layout})
