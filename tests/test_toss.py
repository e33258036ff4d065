"""The toss task: the operator lands the cube in the bin; release timing decides; detection."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from conftest import run_script

from ec2c_gym.chunking import run_cell
from ec2c_gym.envs.registry import TOSS
from ec2c_gym.operators import TossOperator, rollout
from ec2c_gym.tasks.toss import ARM_REACH, BIN_FLOOR_Z, BIN_INNER_HALF, BIN_RIM_Z, CUBE_HALF

EPISODES = 50
#: Thickness (m) of the bin's walls (toss.xml).
WALL_THICKNESS = 0.015


@pytest.mark.slow
def test_operator_success_rate():
    env = gym.make(TOSS)
    successes = sum(
        rollout(env, TossOperator(), seed, record=False).success for seed in range(EPISODES)
    )
    print(f"{TOSS}: operator {successes}/{EPISODES}")
    assert successes >= 0.8 * EPISODES


def _throw(env, seed, **kwargs):
    """Roll out the operator; returns (episode, release speed, peak speed after release)."""
    op = TossOperator(**kwargs)
    speeds: dict[str, float] = {"release": 0.0, "peak": 0.0}

    def on_step(e, obs, info):
        u = e.unwrapped
        v = float(np.linalg.norm(u.data.qvel[u.task.cube_qvel][:3]))
        if op.released and not info["stages"]["grasped"]:
            speeds["release"] = speeds["release"] or v
            speeds["peak"] = max(speeds["peak"], v)

    ep = rollout(env, op, seed, record=False, on_step=on_step)
    return ep, speeds["release"], speeds["peak"]


def test_the_throw_is_physically_plausible():
    env = gym.make(TOSS)
    dt = env.unwrapped.model.opt.timestep
    for seed in range(3):
        ep, release, peak = _throw(env, seed)
        print(f"seed {seed}: release {release:.2f} m/s, peak {peak:.2f} m/s")
        assert ep.stages["grasped"] and ep.success
        # A throw a low-cost arm can make: its joints at most at their velocity limits.
        assert 1.0 < release < 3.0
        # No tunnelling: the cube moves less than the wall thickness per physics step.
        assert peak * dt < WALL_THICKNESS
        bin_xy = env.unwrapped.task.bin_centre(env.unwrapped.record)[:2]
        assert np.hypot(*bin_xy) - BIN_INNER_HALF - 0.02 > ARM_REACH  # out of reach


def test_release_timing_decides():
    env = gym.make(TOSS)
    early = sum(_throw(env, seed, release_delay_s=-0.1)[0].success for seed in range(4))
    slow = sum(_throw(env, seed, swing_fraction=0.5)[0].success for seed in range(4))
    print(f"early release {early}/4, slow swing {slow}/4")
    assert early == 0 and slow == 0


@pytest.mark.parametrize("ticks", [-2, 2])
def test_release_tolerates_two_ticks(ticks):
    # The release sits at the range's maximum over release time on a slowly turning hand path,
    # so an open command two control ticks early or late (what 20 Hz chunks do to it) still lands.
    env = gym.make(TOSS)
    delay = TossOperator().release_delay_s + ticks * env.unwrapped.control_dt
    landed = sum(_throw(env, seed, release_delay_s=delay)[0].success for seed in range(3))
    assert landed == 3


@pytest.mark.slow
def test_operator_lands_through_chunked_inpainting():
    # The paper's protocol: 20 Hz chunks (H 30, E 15, 3x interpolation), 0.1 s latency.
    cell = run_cell(TOSS, "inpaint", 0.1, range(3))
    assert cell.successes == 3


def _place_cube(env, xyz):
    u = env.unwrapped
    u.data.qpos[u.task.cube_qpos] = (*xyz, 1.0, 0.0, 0.0, 0.0)
    u.data.qvel[u.task.cube_qvel] = 0.0
    mujoco.mj_forward(u.model, u.data)


def test_cube_resting_in_the_bin_is_success_and_outside_is_not():
    env = gym.make(TOSS)
    env.reset(seed=0)
    u = env.unwrapped
    b = u.task.bin_centre(u.record)
    _place_cube(env, (b[0] + 0.05, b[1] - 0.05, BIN_FLOOR_Z + CUBE_HALF))
    # Never held: swatted there, not thrown.
    assert u.evaluate().stages["in_bin"] and not u.evaluate().success
    u.record.grasped = True  # as if the arm had held and thrown it
    ev = u.evaluate()
    stages, success = ev.stages, ev.success
    assert success and stages["in_bin"] and stages["landed"]
    # Resting on the table just outside the bin (beyond its wall): not a success.
    _place_cube(env, (b[0] + BIN_INNER_HALF + 0.05, b[1], CUBE_HALF))
    ev = u.evaluate()
    stages, success = ev.stages, ev.success
    assert stages["resting"] and not stages["in_bin"] and not success
    # Over the bin but above the rim (still flying): not in the bin.
    _place_cube(env, (b[0], b[1], BIN_RIM_Z + 0.05))
    assert not u.evaluate().stages["in_bin"]
    # Inside but still moving: not landed.
    _place_cube(env, (b[0], b[1], BIN_FLOOR_Z + CUBE_HALF))
    u.data.qvel[u.task.cube_qvel][:3] = (0.5, 0.0, 0.0)
    assert not u.evaluate().success


def test_a_cube_dropped_outside_never_succeeds():
    env = gym.make(TOSS)
    _, info = env.reset(seed=0)
    for _ in range(120):  # the cube stays on the table where it started
        _, _, term, _, info = env.step(info["command"])
        assert not info["is_success"] and not term


def test_bin_is_randomised_within_its_range():
    env = gym.make(TOSS, bin_range=0.04, perception="exact")
    centres = []
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        centres.append(env.unwrapped.task.bin_centre(env.unwrapped.record)[:2])
        np.testing.assert_allclose(obs["task_state"][10:12], centres[-1], atol=1e-12)
    centres = np.array(centres)
    assert centres.std(axis=0).min() > 0.01
    assert np.abs(centres - [0.95, 0.0]).max() <= 0.04 + 1e-9


def test_object_mass_comes_from_the_keyword_without_compounding():
    for variation in (0.0, 1.0):
        env = gym.make(TOSS, object_mass=0.1, payload_mass=0.5, contact_variation=variation)
        u = env.unwrapped
        for seed in (0, 1, 2, 0):
            env.reset(seed=seed)
            x = u.hidden_params["cube_mass"]
            assert (x == 0.0) == (variation == 0.0)
            assert u.model.body("toss_cube").mass[0] == pytest.approx(0.1 * (1 + x))
            assert u.model.body("payload").mass[0] == pytest.approx(0.5)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"object_mass": 0.0}, "object_mass"),
        ({"object_mass": float("inf")}, "object_mass"),
        ({"bin_range": -0.01}, "bin_range"),
        ({"bin_range": 0.5}, "bin_range"),
    ],
)
def test_bad_keyword_arguments_raise_value_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gym.make(TOSS, **kwargs)


def test_the_toss_overview_shows_the_bin():
    env = gym.make(TOSS, render_mode="rgb_array", render_size=(120, 160))
    env.reset(seed=0)
    u = env.unwrapped
    image = env.render()
    first = u.model.body_geomadr[u.model.body("bin").id]
    u.model.geom_rgba[first : first + u.model.body_geomnum[u.model.body("bin").id], 3] = 0.0
    without = env.render()
    # The bin covers a part of the task's default view (the scene's overview camera stands there).
    assert np.mean(np.any(image != without, axis=-1)) > 0.01


def test_the_toss_landing_script_finds_the_release_and_the_landing(tmp_path):
    """tools/toss_landing.py, one episode: the true-state operator at 60 Hz releases the cube
    upward and lands it within the bin; a call with no driver is a usage error."""
    import json

    out = tmp_path / "rows.json"
    proc = run_script("tools/toss_landing.py", "--episodes", "1", "--operators", "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    (row,) = json.loads(out.read_text())["operator, true state, 60 Hz"]
    assert row["success"] and row["speed"] > 0.5 and row["elevation_deg"] > 10
    assert abs(row["range_m"]) < 0.11 and abs(row["lateral_m"]) < 0.11
    bad = run_script("tools/toss_landing.py")
    assert bad.returncode == 2 and "--operators" in bad.stderr
