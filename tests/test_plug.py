"""The plug tasks: solvable by their operator, E2E replay fails, PlugBlind is blind."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from conftest import run_script

from ec2c_gym.envs.registry import PLUG_BLIND, PLUG_CLEAR
from ec2c_gym.operators import PlugOperator, Replay, rollout
from ec2c_gym.tasks.plug import FACEPLATE_Z, INSERT_DEPTH

EPISODES = 50
MARKERS = ("hole_marker_neg_y", "hole_marker_pos_y", "hole_marker_neg_x", "hole_marker_pos_x")


@pytest.mark.slow
@pytest.mark.parametrize(("env_id", "min_rate"), [(PLUG_CLEAR, 0.9), (PLUG_BLIND, 0.8)])
def test_operator_success_rate(env_id, min_rate):
    env = gym.make(env_id)
    successes = sum(
        rollout(env, PlugOperator(), seed, record=False).success for seed in range(EPISODES)
    )
    print(f"{env_id}: operator {successes}/{EPISODES}")
    assert successes >= min_rate * EPISODES


@pytest.mark.slow
def test_command_replay_succeeds_and_execution_replay_fails():
    env = gym.make(PLUG_CLEAR)
    cmd_ok = exe_ok = 0
    exe_grasped = 0
    for seed in range(10):
        ep = rollout(env, PlugOperator(), seed)
        assert ep.success
        cmd_ok += rollout(env, Replay(ep.commands), seed, record=False).success
        exe = rollout(env, Replay(ep.executions), seed, record=False)
        exe_ok += exe.success
        exe_grasped += exe.stages["grasped"]
    print(f"command replay {cmd_ok}/10, execution replay {exe_ok}/10 (grasped {exe_grasped}/10)")
    assert cmd_ok >= 9
    assert exe_ok <= 3
    assert cmd_ok - exe_ok >= 6


def test_execution_under_clamps_the_plug():
    """E2E clones the executed gripper width, which is the plug's width: no clamping force."""
    env = gym.make(PLUG_CLEAR)
    ep = rollout(env, PlugOperator(), 0)
    widths_c = np.array(ep.commands)[:, 6]
    widths_e = np.array(ep.executions)[:, 6]
    holding = widths_c < 0.01
    assert holding.any()
    assert np.median(widths_e[holding] - widths_c[holding]) > 0.01  # command 12 mm tighter


def _approach_contact(env_id, seed, **kwargs):
    env = gym.make(env_id, **kwargs)
    obs, info = env.reset(seed=seed)
    op = PlugOperator()
    op.reset(env, obs, info)
    u = env.unwrapped
    far = None
    while True:
        obs, _, term, trunc, info = env.step(op(obs, info))
        height = u.task.prong_tips(u.data)[:, 2].min() - FACEPLATE_Z
        if op.phase == "carry" and height > 0.03 and far is None:
            far = obs["task_state"][7:10] - u.task.hole_centre(u.record)
        if op.phase in ("align", "insert") and height < 0.012:
            near = obs["task_state"][7:10] - u.task.hole_centre(u.record)
            return env, far, near
        assert not (term or trunc), "episode ended before the plug reached the faceplate"


def test_blind_hole_estimate_is_off_by_millimetres_near_the_faceplate():
    """PlugBlind's occlusion error (2-4 mm within 2 cm of the faceplate) comes on top of the
    wrist camera's: without the camera's errors (perception exact) it is the whole error, 0
    far from the faceplate and in PlugClear; with them, the camera adds its own (PlugOperator
    reads the truth, so both runs take the same path to the same tick)."""
    for seed in range(3):
        for env_id, blind in ((PLUG_BLIND, True), (PLUG_CLEAR, False)):
            env, far, near = _approach_contact(env_id, seed, perception="exact")
            assert np.abs(far).max() < 1e-12
            if blind:
                assert 0.002 - 1e-12 < np.linalg.norm(near[:2]) < 0.004 + 1e-12
            else:
                assert np.abs(near).max() < 1e-12
            env_cam, _, near_cam = _approach_contact(env_id, seed)
            assert env_cam.unwrapped.data.time == env.unwrapped.data.time
            assert 0.0 < np.linalg.norm(near_cam[:2] - near[:2]) < 0.005  # the camera's


def _marker_pixels(env) -> int:
    u = env.unwrapped
    ids = [u.model.geom(name).id for name in MARKERS]
    with mujoco.Renderer(u.model, 96, 96) as r:
        r.enable_segmentation_rendering()
        r.update_scene(u.data, camera="wrist")
        seg = r.render()
    return int((np.isin(seg[..., 0], ids) & (seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM)).sum())


def test_wrist_camera_loses_the_holes_only_in_blind():
    for seed in range(2):
        env_b, _, _ = _approach_contact(PLUG_BLIND, seed)
        env_c, _, _ = _approach_contact(PLUG_CLEAR, seed)
        assert _marker_pixels(env_b) == 0
        assert _marker_pixels(env_c) > 50


def test_camera_observation_is_an_image():
    env = gym.make(PLUG_CLEAR, cameras=("wrist", "head"), image_size=(64, 80))
    obs, _ = env.reset(seed=0)
    for cam in ("wrist", "head"):
        img = obs["images"][cam]
        assert img.shape == (64, 80, 3) and img.dtype == np.uint8
        assert img.std() > 5  # not a blank frame
    assert env.observation_space.contains(obs)
    env_r = gym.make(PLUG_CLEAR, render_mode="rgb_array", render_size=(120, 160))
    env_r.reset(seed=0)
    assert env_r.render().shape == (120, 160, 3)


def test_resting_on_the_faceplate_is_not_inserted():
    env = gym.make(PLUG_CLEAR, socket_yaw_range=0.0)
    env.reset(seed=0)
    u = env.unwrapped
    hole = u.task.hole_centre(u.record)
    # Prongs 3 mm off the holes, resting on the faceplate: not inside, depth 0.
    u.data.qpos[u.task.plug_qpos][:3] = hole + np.array([0.003, 0.0, 0.028])
    mujoco.mj_forward(u.model, u.data)
    assert max(u.task.insertion_depths(u.data, u.record)) == 0.0
    success = u.evaluate().success
    assert not success
    # Fully inserted: both tips deeper than the documented depth.
    u.data.qpos[u.task.plug_qpos][:3] = hole + np.array([0.0, 0.0, 0.028 - 0.016])
    mujoco.mj_forward(u.model, u.data)
    assert min(u.task.insertion_depths(u.data, u.record)) >= INSERT_DEPTH
    assert u.evaluate().success


def _dropped_tip_depth(chamfer: float, offset_m: float) -> float:
    """How deep (m) the lower prong tip ends below the faceplate after the plug, released at
    rest with its tips 1 mm above the holes and ``offset_m`` off them along x, falls for 1 s."""
    env = gym.make(PLUG_CLEAR, socket_yaw_range=0.0, prong_chamfer=chamfer)
    env.reset(seed=0)
    u = env.unwrapped
    hole = u.task.hole_centre(u.record)
    u.data.qpos[u.task.plug_qpos] = np.concatenate(
        [hole + np.array([offset_m, 0.0, 0.029]), [1, 0, 0, 0]]
    )
    u.data.qvel[u.task.plug_qvel] = 0.0
    mujoco.mj_step(u.model, u.data, round(1.0 / u.model.opt.timestep))
    return FACEPLATE_Z - float(u.task.prong_tips(u.data)[:, 2].min())


def test_a_chamfered_prong_slides_into_a_hole_a_flat_one_stops_on():
    # 0.8 mm off, beyond the 0.5 mm clearance: a flat tip lands on the rim, a 1 mm chamfer
    # meets it on the slope. Centred, both fall to the socket floor (16 mm).
    assert _dropped_tip_depth(0.0, 0.0008) < 0.001
    assert _dropped_tip_depth(0.001, 0.0008) > INSERT_DEPTH
    assert _dropped_tip_depth(0.001, 0.0) > INSERT_DEPTH
    # Beyond the chamfer too (2 mm off), it stops on the faceplate as a flat one does.
    assert _dropped_tip_depth(0.001, 0.002) < 0.001


def test_the_chamfer_keeps_the_prongs_and_their_tips_where_they_were():
    from ec2c_gym.tasks.plug import MAX_PRONG_CHAMFER, prong_vertices

    flat = gym.make(PLUG_CLEAR, prong_chamfer=0.0).unwrapped  # v7's prongs
    env = gym.make(PLUG_CLEAR).unwrapped  # the default: 1 mm
    for u in (flat, env):
        u.reset(seed=3)
    g = env.model.geom("prong_neg_x").id
    assert env.model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH
    assert flat.model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
    mesh = env.model.geom_dataid[g]
    start = env.model.mesh_vertadr[mesh]
    local = env.model.mesh_vert[start : start + env.model.mesh_vertnum[mesh]]
    world = env.data.geom_xpos[g] + local @ env.data.geom_xmat[g].reshape(3, 3).T
    tip = env.data.site_xpos[env.model.site("prong_tip_neg_x").id]
    lowest = world[world[:, 2] < world[:, 2].min() + 1e-6]
    # The tip face: 2 mm square (4 mm less twice the chamfer), centred on the tip site.
    np.testing.assert_allclose(lowest.mean(axis=0), tip, atol=1e-6)
    np.testing.assert_allclose(np.ptp(lowest[:, :2], axis=0), 0.002, atol=1e-6)
    np.testing.assert_allclose(tip, flat.data.site_xpos[flat.model.site("prong_tip_neg_x").id])
    assert prong_vertices(MAX_PRONG_CHAMFER)[-1, 0] > 0.0  # a tip face is left at the largest
    for bad in (-0.0001, MAX_PRONG_CHAMFER + 1e-4):
        with pytest.raises(ValueError, match="prong_chamfer"):
            gym.make(PLUG_CLEAR, prong_chamfer=bad)


def test_socket_pose_is_randomised_within_its_range():
    env = gym.make(PLUG_CLEAR, perception="exact")
    centres, yaws = [], []
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        u = env.unwrapped
        centres.append(u.task.hole_centre(u.record)[:2])
        yaws.append(u.task.socket_yaw(u.record))
        # The holes turn with the socket; the task state reports the yaw.
        holes = u.data.site_xpos[u.task.holes]
        axis = holes[1, :2] - holes[0, :2]
        assert np.arctan2(axis[1], axis[0]) == pytest.approx(u.task.socket_yaw(u.record), abs=1e-9)
        assert obs["task_state"][10] == pytest.approx(u.task.socket_yaw(u.record), abs=1e-12)
    centres = np.array(centres)
    assert centres.std(axis=0).min() > 0.01
    assert np.abs(centres - [0.32, -0.08]).max() <= 0.03 + 1e-9
    assert np.std(yaws) > 0.1 and np.abs(yaws).max() <= 0.35


def test_insertion_is_judged_in_the_socket_frame():
    env = gym.make(PLUG_CLEAR)
    u = env.unwrapped
    for seed in range(50):
        env.reset(seed=seed)
        if abs(u.task.socket_yaw(u.record)) > 0.25:
            break
    yaw = u.task.socket_yaw(u.record)
    hole = u.task.hole_centre(u.record)
    plug = u.data.qpos[u.task.plug_qpos]
    plug[:3] = hole + np.array([0.0, 0.0, 0.028 - 0.016])  # fully down
    plug[3:] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))  # turned like the socket
    mujoco.mj_forward(u.model, u.data)
    assert min(u.task.insertion_depths(u.data, u.record)) >= INSERT_DEPTH
    turned = yaw + np.pi / 2  # across the holes: both prongs miss them
    plug[3:] = (np.cos(turned / 2), 0.0, 0.0, np.sin(turned / 2))
    mujoco.mj_forward(u.model, u.data)
    assert max(u.task.insertion_depths(u.data, u.record)) == 0.0


def _first_jam_and_episode(correction: str):
    """Run PlugBlindOperator(correction) on seed 0, noting where each felt jam happened."""
    from ec2c_gym.envs.episode import run_episode
    from ec2c_gym.operators import PlugBlindOperator

    env = gym.make(PLUG_BLIND)
    op = PlugBlindOperator(correction=correction)
    jams = []
    original = op.on_jam

    def on_jam():
        u = env.unwrapped
        jams.append(
            (
                op.side_view,
                float(u.task.prong_tips(u.data)[:, 2].max() - u.task.hole_centre(u.record)[2]),
            )
        )
        original()

    op.on_jam = on_jam
    out = run_episode(env, op, 0)
    u = env.unwrapped
    # It acted on the task state's estimate, which near the faceplate is off by the blind error.
    off = np.linalg.norm((op.estimate - u.task.hole_centre(u.record))[:2])
    assert 0.0015 < off < 0.0045
    # The first jam is felt on the faceplate (the prongs stopped on it, not in the air), before
    # any side view.
    assert jams and jams[0][0] is False and abs(jams[0][1]) < 0.002
    return op, out


def test_the_blind_operator_aims_at_the_estimate_and_reaims_after_a_felt_jam():
    from ec2c_gym.operators import PlugBlindOperator, make_operator

    made = make_operator(PLUG_BLIND)
    assert type(made) is PlugBlindOperator and made.correction == "reaim"  # the recording default
    op, out = _first_jam_and_episode("reaim")
    assert out.success and not op.side_view and op.corrections >= 1
    assert op.episode_stats()["corrections"] == op.corrections


def test_the_side_view_correction_is_kept_as_an_option():
    op, out = _first_jam_and_episode("side_view")
    assert op.side_view and out.success
    assert op.corrections >= 1 and op.episode_stats()["corrections"] == op.corrections


def test_the_blind_operator_searches_by_feel_on_request():
    from ec2c_gym.envs.episode import run_episode
    from ec2c_gym.operators import PlugBlindOperator

    with pytest.raises(ValueError, match="correction"):
        PlugBlindOperator(correction="guess")
    env = gym.make(PLUG_BLIND, max_episode_steps=600)
    op = PlugBlindOperator(correction="spiral")
    run_episode(env, op, 0)
    assert not op.side_view and op.corrections >= 1


def _holes_unavailable(env, monkeypatch, prongs: bool = False):
    """Make the record's true holes (and with ``prongs`` the true prong tips) unreadable: a
    correction that reads them fails loudly."""

    def hidden(*args):
        raise AssertionError("the correction read the true holes or prongs")

    monkeypatch.setattr(env.unwrapped.task, "hole_centre", hidden)
    if prongs:
        monkeypatch.setattr(env.unwrapped.task, "prong_tips", hidden)


def _without_wrench(op):
    """``op`` judging a press with the wrench taken out of its info."""
    original = op.pressing
    op.pressing = lambda info, original=original: original(  # type: ignore[method-assign]
        {k: v for k, v in info.items() if k != "tcp_wrench"}
    )
    return op


def test_the_reaim_reads_neither_the_holes_nor_the_prongs_nor_the_wrench(monkeypatch):
    """The re-aim, bare and through the observation, inserts with the true holes, the true
    prongs and the wrench all unreadable: it has only what a policy's observation holds."""
    from ec2c_gym.envs.episode import run_episode
    from ec2c_gym.operators import PlugBlindOperator, rollout
    from ec2c_gym.operators.observed import ObservationOnly

    env = gym.make(PLUG_BLIND)
    _holes_unavailable(env, monkeypatch, prongs=True)
    for seed in (0, 2):
        op = _without_wrench(PlugBlindOperator())
        out = run_episode(env, op, seed)
        assert out.success and op.corrections >= 1 and op.phase.startswith("reaim"), seed
    inner = _without_wrench(PlugBlindOperator())
    # Seed 3 jams through the observation (v8's lead-in takes seed 4 in without one).
    assert rollout(env, ObservationOnly(inner), 3, record=False).success
    assert inner.corrections >= 1


def test_the_feel_correction_inserts_without_the_holes_or_the_wrench(monkeypatch):
    from ec2c_gym.envs.episode import run_episode
    from ec2c_gym.operators import PlugBlindOperator

    env = gym.make(PLUG_BLIND)
    _holes_unavailable(env, monkeypatch)
    inserted = []
    for seed in range(4):  # the search finds the holes in about half to three quarters
        op = _without_wrench(PlugBlindOperator(correction="feel"))
        inserted.append(run_episode(env, op, seed).success)
        assert not op.side_view and op.corrections >= 1, seed
    assert sum(inserted) >= 2, inserted


def test_the_feel_correction_works_through_the_observation(monkeypatch):
    from ec2c_gym.operators import PlugBlindOperator, rollout
    from ec2c_gym.operators.observed import ObservationOnly

    # The mechanism at the nominal physics (its thresholds were set there; under the default
    # hidden variation it inserts fewer: docs/hidden.md).
    env = gym.make(PLUG_BLIND, contact_variation=0)
    _holes_unavailable(env, monkeypatch)
    inserted = []
    for seed in range(4):
        inner = PlugBlindOperator(correction="feel")
        inserted.append(rollout(env, ObservationOnly(inner), seed, record=False).success)
        assert inner.corrections >= 1 and not inner.side_view
    assert sum(inserted) >= 2, inserted


def test_square_spiral_sweeps_strips_along_the_axes():
    from ec2c_gym.operators.plug_blind import square_spiral

    corners = square_spiral(0.001, 0.004)
    legs = np.diff(corners, axis=0)
    assert (np.count_nonzero(legs, axis=1) == 1).all()  # one axis at a time
    assert np.abs(corners).max() > 0.004 and np.allclose(
        np.abs(legs).sum(1)[:4], [1e-3, 1e-3, 2e-3, 2e-3]
    )


def test_the_blind_operators_correction_is_recorded_with_each_episode():
    from ec2c_gym.datasets.simulate import simulate_episode
    from ec2c_gym.operators import PlugBlindOperator
    from ec2c_gym.operators.human import HumanOperator
    from ec2c_gym.operators.observed import ObservationOnly

    assert PlugBlindOperator().settings() == {"correction": "reaim"}
    assert HumanOperator(PlugBlindOperator(correction="feel")).settings() == {"correction": "feel"}
    assert ObservationOnly(PlugBlindOperator(correction="spiral")).settings()["correction"] == (
        "spiral"
    )
    env = gym.make(PLUG_BLIND, max_episode_steps=30)
    meta = simulate_episode(env, PlugBlindOperator(correction="side_view"), 0)["meta"]
    assert meta["operator"] == "PlugBlindOperator"
    assert meta["operator_settings"] == {"correction": "side_view"}


def test_the_plug_alignment_script_measures_the_prongs_at_the_faceplate(tmp_path):
    """tools/plug_alignment.py, one episode: the operator planned on the true state arrives
    within the clearance's reach and inserts; a call with no driver is a usage error."""
    import json

    out = tmp_path / "rows.json"
    proc = run_script(
        "tools/plug_alignment.py", "--episodes", "1", "--operators", "--json", str(out)
    )
    assert proc.returncode == 0, proc.stderr
    (true,) = json.loads(out.read_text())["operator, true state"]
    assert true["success"] and 0.0 <= true["lateral_mm"] < 1.0 and true["yaw_deg"] < 0.5
    assert "operator, observed: inserted" in proc.stdout
    bad = run_script("tools/plug_alignment.py")
    assert bad.returncode == 2 and "--operators" in bad.stderr
