"""Conveyor sorting: solvable by its operator, a physical belt, and mass seen only as mismatch."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from ec2c_gym.envs.registry import CONVEYOR_SORT
from ec2c_gym.operators import ConveyorOperator, rollout
from ec2c_gym.operators.conveyor import lift_mismatch
from ec2c_gym.tasks.conveyor import (
    BIN_RIM_Z,
    HEAVY_BIN,
    LATERAL_RANGE,
    LIGHT_BIN,
    OBJECT_REST_Z,
    START_Y_RANGE,
)

ENV_ID = CONVEYOR_SORT
EPISODES = 50


@pytest.mark.slow
def test_operator_sorts_at_least_90_percent():
    env = gym.make(ENV_ID)
    counts = {"grasped": 0, "placed": 0, "sorted": 0}
    successes = heavy = 0
    for seed in range(EPISODES):
        ep = rollout(env, ConveyorOperator(), seed, record=False)
        assert not ep.unstable
        for k in counts:
            counts[k] += ep.stages[k]
        successes += ep.success
        heavy += env.unwrapped.record.heavy
    print(
        f"{ENV_ID}: operator grasp {counts['grasped']}/{EPISODES}, place {counts['placed']}/"
        f"{counts['grasped']}, sort {counts['sorted']}/{counts['placed']} ({heavy} heavy)"
    )
    assert successes == counts["sorted"]
    assert successes >= 0.9 * EPISODES
    assert 10 <= heavy <= 40  # both masses occur


def _put_object(env, xyz, carried=True):
    """Put the box at ``xyz``; ``carried``: as if the arm had lifted it there."""
    u = env.unwrapped
    u.record.grasped = carried
    u.data.qpos[u.task.obj_qpos] = (*xyz, 1.0, 0.0, 0.0, 0.0)
    u.data.qvel[u.task.obj_qvel] = 0.0
    mujoco.mj_forward(u.model, u.data)
    ev = u.evaluate()
    return (
        ev.stages,
        ev.success,
        sum(w * t for w, t in zip(u.reward.weights, ev.terms, strict=True)),
    )


@pytest.mark.parametrize("heavy", [False, True])
def test_stages_follow_the_paper(heavy):
    env = gym.make(ENV_ID)
    _, info = env.reset(seed=0, options={"heavy": heavy})
    assert info["stages"] == {"grasped": False, "placed": False, "sorted": False}
    assert not info["is_success"]
    right, wrong = (HEAVY_BIN, LIGHT_BIN) if heavy else (LIGHT_BIN, HEAVY_BIN)
    # In the bin for its mass: placed and sorted (success); the earlier stage is implied.
    # Knocked into the right bin without being carried: neither placed nor sorted.
    stages, success, _ = _put_object(env, (right[0], right[1], right[2] + 0.026), carried=False)
    assert not any(stages.values()) and not success
    stages, success, reward_right = _put_object(env, (right[0], right[1], right[2] + 0.026))
    assert stages == {"grasped": True, "placed": True, "sorted": True} and success
    # In the other bin: placed, not sorted.
    stages, success, reward_wrong = _put_object(env, (wrong[0], wrong[1], wrong[2] + 0.026))
    assert stages == {"grasped": True, "placed": True, "sorted": False} and not success
    assert reward_right > reward_wrong
    # Above the right bin but higher than its rim, or just outside its walls: not placed.
    stages, _, _ = _put_object(env, (right[0], right[1], BIN_RIM_Z + 0.03))
    assert not stages["placed"] and not stages["sorted"]
    stages, _, _ = _put_object(env, (right[0] + 0.07, right[1], right[2] + 0.026))
    assert not stages["placed"] and not stages["sorted"]
    # Floating above the belt without the gripper: not grasped.
    stages, _, _ = _put_object(env, (0.32, 0.0, OBJECT_REST_Z + 0.05), carried=False)
    assert not any(stages.values())
    env.unwrapped.task.update(env.unwrapped.data, env.unwrapped.record)
    assert not env.unwrapped.record.grasped


def test_grasp_stage_needs_the_box_lifted_between_the_fingers():
    env = gym.make(ENV_ID)
    obs, info = env.reset(seed=1)
    op = ConveyorOperator()
    op.reset(env, obs, info)
    seen = []
    while True:
        obs, _, term, trunc, info = env.step(op(obs, info))
        seen.append((op.phase, info["stages"]["grasped"]))
        if term or trunc:
            break
    assert info["is_success"]
    assert not any(g for p, g in seen if p in ("approach", "descend", "close"))
    assert all(g for p, g in seen if p in ("hold", "carry", "lower"))


def test_belt_carries_the_box_and_stops_carrying_it_once_lifted():
    speed = 0.05
    env = gym.make(ENV_ID, conveyor_speed=speed)
    obs, info = env.reset(seed=2)
    u = env.unwrapped
    home = info["command"].copy()
    p0 = u.task.object_position(u.data)
    for _ in range(60):  # 1 s, the arm holding its home pose away from the belt
        obs, _, _, _, info = env.step(home)
    p1 = u.task.object_position(u.data)
    np.testing.assert_allclose(p1 - p0, [0.0, -speed * 1.0, 0.0], atol=5e-4)
    np.testing.assert_allclose(u.task.object_velocity(u.data), [0.0, -speed, 0.0], atol=1e-3)

    op = ConveyorOperator()
    op.reset(env, obs, info)
    while op.phase != "carry":
        obs, _, term, trunc, info = env.step(op(obs, info))
        assert not (term or trunc)
    # Lifted and held still: the box no longer moves, the belt still does.
    held = info["command"].copy()
    for _ in range(15):
        obs, _, _, _, info = env.step(held)
    assert u.task.object_position(u.data)[2] > OBJECT_REST_Z + 0.05
    assert info["stages"]["grasped"]
    assert np.abs(u.task.object_velocity(u.data)).max() < 0.004
    assert u.task.belt_velocity(u.data) == pytest.approx(-speed, abs=1e-4)


@pytest.mark.slow
@pytest.mark.parametrize(("variation", "margin_m"), [(0.0, 0.001), (1.0, 0.0)])
def test_vertical_mismatch_peak_separates_heavy_from_light(variation, margin_m):
    # At the nominal physics by 1 mm; under the default hidden variation the servos' gains and
    # compensation (drawn per episode) blur the cue: seeds 100-119 still separate, by 0.7 mm.
    env = gym.make(ENV_ID, contact_variation=variation)
    peaks: dict[bool, list[float]] = {False: [], True: []}
    for seed in range(100, 120):
        _, peak, heavy, stages = lift_mismatch(env, seed)
        assert stages["grasped"]
        peaks[heavy].append(peak)
    light, heavy = np.array(peaks[False]), np.array(peaks[True])
    print(
        f"peak eps_z light {1e3 * light.mean():.2f} +- {1e3 * light.std():.2f} mm "
        f"[{1e3 * light.min():.2f}, {1e3 * light.max():.2f}] (n={len(light)}), heavy "
        f"{1e3 * heavy.mean():.2f} +- {1e3 * heavy.std():.2f} mm "
        f"[{1e3 * heavy.min():.2f}, {1e3 * heavy.max():.2f}] (n={len(heavy)})"
    )
    assert len(light) >= 5 and len(heavy) >= 5
    assert heavy.min() > light.max() + margin_m  # every heavy peak above every light one


def test_mass_is_invisible_in_observations():
    """Same seed, either mass: identical observations, images and geoms until the arm lifts."""
    envs = {h: gym.make(ENV_ID, cameras=("wrist", "head")) for h in (False, True)}
    outs = {h: envs[h].reset(seed=4, options={"heavy": h}) for h in envs}
    assert envs[True].unwrapped.record.object_mass > envs[False].unwrapped.record.object_mass
    (obs_l, info_l), (obs_h, info_h) = outs[False], outs[True]
    for key in ("execution", "command", "state", "task_state"):
        np.testing.assert_array_equal(obs_l[key], obs_h[key])
    for cam in ("wrist", "head"):
        np.testing.assert_array_equal(obs_l["images"][cam], obs_h["images"][cam])
    ml, mh = envs[False].unwrapped.model, envs[True].unwrapped.model
    for field in ("geom_size", "geom_rgba", "geom_matid", "geom_type", "geom_friction"):
        np.testing.assert_array_equal(getattr(ml, field), getattr(mh, field))
    # The box rides the belt for a second: the task state stays the same within micrometres.
    for _ in range(60):
        obs_l, _, _, _, _ = envs[False].step(info_l["command"])
        obs_h, _, _, _, _ = envs[True].step(info_h["command"])
    np.testing.assert_allclose(obs_l["task_state"], obs_h["task_state"], atol=2e-6)
    np.testing.assert_allclose(obs_l["execution"], obs_h["execution"], atol=1e-9)


def test_mass_drawn_per_episode_from_the_nominal_values():
    env = gym.make(ENV_ID, object_masses=(0.08, 0.3))
    u = env.unwrapped
    body = u.task.obj_body
    inertia_per_kg = u.scene.nominal_inertia[body] / u.scene.nominal_mass[body]
    masses = []
    for seed in range(60):
        env.reset(seed=seed)
        masses.append(u.model.body_mass[body])
        assert u.record.object_mass == (0.3 if u.record.heavy else 0.08)
        assert u.model.body_mass[body] == u.record.object_mass
        np.testing.assert_allclose(
            u.model.body_inertia[body], inertia_per_kg * u.record.object_mass
        )
        assert u.model.body_subtreemass[body] == pytest.approx(u.record.object_mass)
    assert set(np.round(masses, 6)) == {0.08, 0.3}
    assert 15 <= sum(m == 0.3 for m in masses) <= 45


def test_reset_randomises_the_start_along_and_across_the_belt():
    env = gym.make(ENV_ID)
    starts = []
    for seed in range(30):
        obs, _ = env.reset(seed=seed)
        starts.append(env.unwrapped.task.object_position(env.unwrapped.data))
        np.testing.assert_allclose(obs["task_state"][10:16], [*LIGHT_BIN, *HEAVY_BIN])
    starts = np.array(starts)
    assert START_Y_RANGE[0] <= starts[:, 1].min() and starts[:, 1].max() <= START_Y_RANGE[1]
    assert np.abs(starts[:, 0] - 0.32).max() <= LATERAL_RANGE + 1e-12
    assert starts[:, 1].std() > 0.015 and starts[:, 0].std() > 0.003
    np.testing.assert_allclose(starts[:, 2], OBJECT_REST_Z)
    a = env.reset(seed=7)[0]["task_state"]
    b = env.reset(seed=7)[0]["task_state"]
    np.testing.assert_array_equal(a, b)


def test_payload_and_speed_knobs_keep_the_task_solvable():
    for kwargs in ({"payload_mass": 0.5}, {"conveyor_speed": 0.08}, {"conveyor_speed": 0.0}):
        env = gym.make(ENV_ID, **kwargs)
        ok = sum(rollout(env, ConveyorOperator(), s, record=False).success for s in range(4))
        assert ok >= 3, kwargs
    env = gym.make(ENV_ID, payload_mass=0.5)
    u = env.unwrapped
    assert u.model.body_mass[u.arms[0].payload_body] == pytest.approx(0.5)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"conveyor_speed": -0.01}, "conveyor_speed"),
        ({"conveyor_speed": 0.5}, "conveyor_speed"),
        ({"conveyor_speed": float("nan")}, "conveyor_speed"),
        ({"object_masses": (0.35, 0.05)}, "light < heavy"),
        ({"object_masses": (0.05, 0.05)}, "light < heavy"),
        ({"object_masses": (0.05,)}, "pair"),
        ({"object_masses": (0.05, 0.35, 1.0)}, "pair"),
        ({"object_masses": 0.35}, "pair"),
        ({"object_masses": (0.0, 0.35)}, "light mass"),
        ({"object_masses": (0.05, 5.0)}, "heavy mass"),
        ({"object_masses": (0.05, float("inf"))}, "finite"),
    ],
)
def test_bad_kwargs_raise_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make(ENV_ID, **kwargs)


def test_bad_reset_option_raises():
    env = gym.make(ENV_ID)
    with pytest.raises(ValueError, match="heavy"):
        env.reset(seed=0, options={"heavy": "yes"})


@pytest.mark.slow
def test_the_mass_classifier_table_runs(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).parents[1] / "tools" / "mass_mismatch.py"
    proc = subprocess.run(
        [sys.executable, str(script), "--classifier", "10", "--episodes", "0"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = [r for r in proc.stdout.splitlines() if r.startswith("| ") and "episodes" not in r]
    assert len(rows) == 6  # three encoder models x variation off / on
    for row in rows:  # an accuracy per input, parsed as numbers
        [float(v) for v in row.strip("| ").split(" | ")[-2:]]
