"""The operator-derived chunk policy (``ec2c_gym.chunking.planner``): its plans, their
committed prefixes, and what it tells its operator of the execution's holds."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ec2c_gym  # noqa: F401  (registers the ids)
from ec2c_gym.chunking.planner import (
    CommandRecorder,
    OperatorChunkPolicy,
    operator_chunk_runner,
    run_cell,
    run_operator,
)
from ec2c_gym.envs.registry import CONVEYOR_SORT, TOSS
from ec2c_gym.operators import ConveyorOperator, TossOperator

ENV_ID = CONVEYOR_SORT
#: The conveyor operator's free-space speed (m/s) times the control period: its largest
#: tick-to-tick command step (m).
OPERATOR_STEP_M = 0.25 / 60.0


class Recording:
    """Wraps a chunk policy and keeps every (prefix, mask, chunk) it saw."""

    def __init__(self, policy):
        self.policy = policy
        self.calls: list[tuple[np.ndarray | None, np.ndarray | None, np.ndarray]] = []

    def reset(self, env, obs, info):
        self.calls = []
        self.policy.reset(env, obs, info)

    def __call__(self, obs, prefix=None, mask=None):
        chunk = self.policy(obs, prefix=prefix, mask=mask)
        self.calls.append((prefix, mask, chunk))
        return chunk


@pytest.mark.parametrize("latency", [0.0, 0.05])
def test_inpaint_solves_conveyor_at_near_zero_latency(latency):
    cell = run_cell(ENV_ID, "inpaint", latency, [0, 1])
    assert [r.success for r in cell.reports] == [True, True]
    assert not any(r.unstable for r in cell.reports)
    assert cell.n_plans >= 2 * 5


@pytest.mark.slow
def test_zero_latency_every_mode_reproduces_the_operator():
    op = run_operator(ENV_ID, [3])
    assert op.successes == 1
    for mode in ("sync", "naive_async", "temporal_ensemble", "inpaint"):
        cell = run_cell(ENV_ID, mode, 0.0, [3])
        assert cell.successes == 1, mode
        # Same task timeline as the operator's (the chunks are its commands, interpolated).
        assert abs(cell.reports[0].steps - op.reports[0].steps) <= 3, mode


def test_inpaint_chunk_starts_with_the_committed_prefix_and_joins_it_smoothly():
    latency, k = 0.2, 3  # 12 ticks: 4 committed model steps
    env = CommandRecorder(gym.make(ENV_ID))
    runner, policy = operator_chunk_runner(env, ConveyorOperator, "inpaint", latency)
    rec = Recording(policy)
    runner.policy = rec
    report = runner.run_episode(0)
    assert report.success
    cmds = np.array(env.commands)
    assert len(rec.calls) >= 5
    for i, (prefix, mask, chunk) in enumerate(rec.calls):
        n_c = int(mask.sum())
        assert n_c == 4
        np.testing.assert_array_equal(chunk[:n_c], prefix[:n_c])
        # The first generated model step is the operator's motion over one model step.
        assert np.linalg.norm(chunk[n_c, :3] - prefix[n_c - 1, :3]) <= 1.1 * k * OPERATOR_STEP_M
        # The executed command at the switch (tick t0 + n_c * k) continues the old one.
        switch = i * 45 + n_c * k
        if switch < len(cmds):
            jump = np.linalg.norm(cmds[switch, :3] - cmds[switch - 1, :3])
            assert jump <= 1.1 * OPERATOR_STEP_M, (i, jump)
    steps = np.linalg.norm(np.diff(cmds[:, :3], axis=0), axis=1)
    assert steps.max() <= 1.1 * OPERATOR_STEP_M


def test_naive_async_jumps_where_inpaint_does_not():
    # The discriminating power of the continuity check: naive async discards the first d ticks
    # of a chunk planned as if it ran from the inference start, so its first switch jumps by
    # about d ticks of operator motion.
    cell = run_cell(ENV_ID, "naive_async", 0.2, [0])
    assert cell.max_command_steps[0] > 5 * OPERATOR_STEP_M
    smooth = run_cell(ENV_ID, "inpaint", 0.2, [0])
    assert smooth.max_command_steps[0] <= 1.1 * OPERATOR_STEP_M
    assert smooth.mean_jerk < cell.mean_jerk


def test_planning_leaves_the_real_episode_untouched():
    env = gym.make(ENV_ID)
    u = env.unwrapped
    obs, info = env.reset(seed=4)
    policy = OperatorChunkPolicy(ConveyorOperator)
    policy.reset(env, obs, info)
    for _ in range(5):
        obs, *_ = env.step(info["command"])
    state = (u.data.qpos.copy(), u.data.qvel.copy(), u.data.time, u._tick)
    chunk = policy(obs)
    assert chunk.shape == (30, 7) and np.isfinite(chunk).all()
    np.testing.assert_array_equal(u.data.qpos, state[0])
    np.testing.assert_array_equal(u.data.qvel, state[1])
    assert (u.data.time, u._tick) == state[2:]
    # The chunk is the operator's plan from here: it heads for the (moving) box.
    box = u.task.object_position(u.data)[:2]
    assert np.linalg.norm(chunk[-1, :2] - box) < np.linalg.norm(chunk[0, :2] - box) - 0.05
    # The real episode goes on exactly as without the plan.
    a = env.step(info["command"])[0]["state"]
    env2 = gym.make(ENV_ID)
    _, info2 = env2.reset(seed=4)
    for _ in range(6):
        b = env2.step(info2["command"])[0]["state"]
    np.testing.assert_array_equal(a, b)


def test_policy_errors():
    policy = OperatorChunkPolicy(ConveyorOperator)
    with pytest.raises(RuntimeError, match="reset"):
        policy({"command": np.zeros((1, 7))})
    env = gym.make(ENV_ID, obs_mode="E")
    obs, info = env.reset(seed=0)
    policy.reset(env, obs, info)
    with pytest.raises(ValueError, match="command"):
        policy(obs)
    with pytest.raises(ValueError, match="exec_horizon"):
        OperatorChunkPolicy(ConveyorOperator, horizon=10, exec_horizon=11)


class _PauseLog(ConveyorOperator):
    """The conveyor operator, logging what it is told of the execution's next hold."""

    def reset(self, env, obs, info):
        super().reset(env, obs, info)
        self.told: list[int | None] = []

    def __call__(self, obs, info):
        self.told.append(self.ticks_to_pause)
        return super().__call__(obs, info)


@pytest.mark.parametrize("mode", ["sync", "inpaint"])
def test_only_a_sync_planner_tells_its_operator_when_the_execution_holds(mode):
    env = gym.make(ENV_ID)
    _, policy = operator_chunk_runner(env, _PauseLog, mode, 0.1)
    obs, info = env.reset(seed=0)
    policy.reset(env, obs, info)
    policy(obs)
    told = policy._snaps[policy.horizon].told
    block = policy.exec_horizon * policy.interp  # 45 ticks between holds
    assert len(told) == policy.horizon * policy.interp
    if mode == "sync":
        assert told[:block] == list(range(block, 0, -1)) and told[block] == block
    else:
        assert set(told) == {None}


def test_the_toss_waits_for_a_chunk_its_swing_fits_in():
    env = gym.make(TOSS)
    op = TossOperator()
    op.reset(env, *env.reset(seed=0))
    assert op._swing_fits()  # one command a tick: never held
    op.tell_pause(19, 45)
    assert not op._swing_fits()  # 0.25 s run-up + 0.065 s to the open command: 19 ticks, + 1
    op.tell_pause(20, 45)
    assert op._swing_fits()
    # Chunks too short for the swing: it starts right after a hold, not never.
    op.tell_pause(14, 15)
    assert not op._swing_fits()
    op.tell_pause(15, 15)
    assert op._swing_fits()
    op.reset(env, *env.reset(seed=1))  # what it was told belongs to the last episode
    assert op.ticks_to_pause is None and op._swing_fits()


@pytest.mark.parametrize(
    ("ticks", "period", "message"),
    [(0, 45, "ticks must be"), (1.5, 45, "ticks must be"), (True, 45, "ticks must be"),
     (5, 0, "period must be"), (46, 45, r"ticks \(46\) must be <= period \(45\)")],
)  # fmt: skip
def test_a_pause_told_in_anything_but_whole_ticks_is_a_value_error(ticks, period, message):
    with pytest.raises(ValueError, match=message):
        TossOperator().tell_pause(ticks, period)


def test_the_sync_toss_still_throws_when_no_chunk_holds_its_swing():
    # 5 model steps of 3 ticks: a 15-tick chunk, shorter than the 20-tick swing.
    env = gym.make(TOSS)
    runner, policy = operator_chunk_runner(env, TossOperator, "sync", 0.1, exec_horizon=5)
    runner.run_episode(900_000)
    thrower = min(policy._snaps.items())[1]  # where the last plan began
    assert thrower.pause_period == 15 and thrower.released and thrower.phase == "follow"


def test_the_sync_planner_lands_the_toss_where_a_hold_spoiled_its_swing():
    # Seeds on which the privileged sync planner missed when its operator swung regardless of
    # the holds (16/20 of 900,000-900,019).
    cell = run_cell(TOSS, "sync", 0.1, [900_001, 900_003])
    assert cell.successes == 2
