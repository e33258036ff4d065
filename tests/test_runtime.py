"""Action-chunk execution under inference latency: the executor, the latency model and the
ChunkRunner, through the Python API."""

from __future__ import annotations

import math
import re

import gymnasium as gym
import numpy as np
import pytest

import ec2c_gym  # noqa: F401  (registers the ids)
from ec2c_gym import _core
from ec2c_gym.chunking.adapter import LeRobotPolicyAdapter, as_chunk_policy
from ec2c_gym.chunking.report import EpisodeReport, motion_jerk
from ec2c_gym.chunking.runner import MODES, ChunkRunner
from ec2c_gym.envs.registry import PLUG_CLEAR

DT = 1.0 / 60.0


def make(mode: str, h: int = 4, e: int | None = 2, k: int = 2, dim: int = 1, **kw):
    if mode == "temporal_ensemble":
        e = 1
    x = _core.ChunkExecutor(dim, horizon=h, exec_horizon=e, interp=k, mode=mode, **kw)
    x.reset(np.zeros(dim))
    return x


def drive(x, plan, n):
    """Runs ``n`` ticks, popping ``(latency, chunk)`` at each due inference (delivered at once).
    Returns the commands (n, D), the inference start ticks and the (prefix, mask) pairs."""
    plan = list(plan)
    cmds, starts, prefixes = [], [], []
    for _ in range(n):
        if x.needs_inference():
            d, chunk = plan.pop(0)
            starts.append(x.now)
            committed = x.begin_inference(d)
            prefixes.append((committed.prefix, committed.mask))
            x.deliver_chunk(np.asarray(chunk, dtype=np.float64).reshape(x.horizon, x.dim))
        cmds.append(x.tick())
    return np.array(cmds), starts, prefixes


def col(values):
    return np.asarray(values, dtype=np.float64).reshape(-1, 1)


# ---------------------------------------------------------------------------------- boundaries
def test_the_modes_are_the_ones_the_executor_takes():
    """MODES, written once in Python, is the compiled executor's list, in its order."""
    with pytest.raises(_core.CoreError, match="mode: expected one of") as refused:
        _core.ChunkExecutor(1, mode="none")
    assert tuple(re.findall(r'"(\w+)"', str(refused.value).partition("got")[0])) == MODES
    for mode in MODES:
        assert _core.ChunkExecutor(1, mode=mode).mode == mode


@pytest.mark.parametrize(
    ("mode", "latency", "starts"),
    [
        ("sync", 3, [0, 7, 14, 21]),  # period E*k + d = 4 + 3
        ("sync", 0, [0, 4, 8, 12, 16, 20]),
        ("naive_async", 3, [0, 4, 8, 12, 16, 20]),  # period E*k = 4 whatever d
        ("inpaint", 4, [0, 4, 8, 12, 16, 20]),
        ("temporal_ensemble", 3, list(range(0, 24, 2))),  # every model step (k = 2)
    ],
)
def test_chunk_boundaries(mode, latency, starts):
    x = make(mode)
    _, got, _ = drive(x, [(latency, np.ones(4))] * 20, 24)
    assert got == starts
    assert x.n_inferences == len(starts)


def test_paper_timing_boundaries():
    # H = 30, E = 15, k = 3 at 60 Hz: a new chunk every 45 ticks (0.75 s) in the async modes.
    x = _core.ChunkExecutor(7)
    assert (x.horizon, x.exec_horizon, x.interp, x.mode) == (30, 15, 3, "inpaint")
    assert x.max_latency_ticks == 45
    x.reset(np.zeros(7))
    _, starts, _ = drive(x, [(12, np.zeros((30, 7)))] * 5, 180)
    assert starts == [0, 45, 90, 135]


# ------------------------------------------------------------------------------ interpolation
def test_interpolation_from_the_executing_command():
    # k = 3: model step j is reached at the end of its 3 ticks, linear from the previous step;
    # the first step is interpolated from the command executing at inference start (here 3).
    x = _core.ChunkExecutor(2, horizon=3, exec_horizon=2, interp=3, mode="sync")
    x.reset([3.0, -3.0])
    x.begin_inference(0)
    x.deliver_chunk([[6.0, 0.0], [9.0, 3.0], [0.0, 0.0]])
    got = np.array([x.tick() for _ in range(6)])
    np.testing.assert_allclose(got[:, 0], [4, 5, 6, 7, 8, 9], atol=1e-12)
    np.testing.assert_allclose(got[:, 1], [-2, -1, 0, 1, 2, 3], atol=1e-12)
    # Knots are hit exactly (no rounding drift).
    assert got[2, 0] == 6.0 and got[5, 0] == 9.0


# ------------------------------------------------------------------------------------- modes
def test_sync_holds_then_runs_the_chunk_from_its_first_step():
    x = make("sync")
    cmds, _, prefixes = drive(x, [(3, [10, 20, 30, 40]), (1, [100, 200, 300, 400])], 11)
    np.testing.assert_allclose(cmds[:, 0], [0, 0, 0, 5, 10, 15, 20, 20, 60, 100, 150])
    prefix, mask = prefixes[0]
    assert prefix.shape == (4, 1) and mask.shape == (4,)
    assert not mask.any()  # nothing of a sync chunk's time line is committed


def test_naive_async_keeps_the_old_buffer_and_discards_the_first_d_ticks():
    x = make("naive_async")
    plan = [(1, [10, 20, 30, 40]), (3, [100, 200, 300, 400]), (0, [0, 0, 0, 0])]
    cmds, starts, _ = drive(x, plan, 9)
    assert starts == [0, 4, 8]
    # Ticks 4..6 still run the old chunk (25, 30, 35); the new one takes over at tick 7 with
    # its own tick 3 (200): the jump naive async is known for.
    np.testing.assert_allclose(cmds[:, 0], [0, 10, 15, 20, 25, 30, 35, 200, 100])


def test_inpaint_prefix_mask_and_seamless_continuation():
    x = make("inpaint", dim=2)
    a = np.array([[10, -10], [20, -20], [30, -30], [40, -40]], dtype=float)
    b = np.array([[100, 1], [200, 2], [300, 3], [400, 4]], dtype=float)
    cmds, _, prefixes = drive(x, [(1, a), (3, b)], 8)
    # Inference 1, d = 1 < k: one committed model step, the held initial command.
    p0, m0 = prefixes[0]
    np.testing.assert_array_equal(p0, np.zeros((4, 2)))
    np.testing.assert_array_equal(m0, [1, 0, 0, 0])
    # Inference 2 at tick 4, d = 3: ceil(3 / 2) = 2 committed model steps, the old buffer's
    # values at ticks 5 and 7 (where the new chunk's model steps 0 and 1 land), padded with
    # the last committed one.
    p1, m1 = prefixes[1]
    np.testing.assert_allclose(p1, [[30, -30], [40, -40], [40, -40], [40, -40]])
    np.testing.assert_array_equal(m1, [1, 1, 0, 0])
    # Row 0 of a was replaced by the committed 0, and b's generated prefix is discarded: tick
    # 7 runs the committed 40, not b's 200.
    np.testing.assert_allclose(cmds[:, 0], [0, 0, 10, 20, 25, 30, 35, 40])
    np.testing.assert_allclose(cmds[:, 1], [0, 0, -10, -20, -25, -30, -35, -40])
    assert x.now == 8 and x.needs_inference()
    committed = x.begin_inference(0)
    p2, m2 = committed.prefix, committed.mask
    np.testing.assert_allclose(p2, np.tile([40, -40], (4, 1)))  # nothing committed: current
    np.testing.assert_array_equal(m2, np.zeros(4))


def test_inpaint_switch_rounds_up_to_the_model_step_boundary():
    # k = 3, d = 4: the old ramp continues through t0 + 5 although the chunk arrived at t0 + 4.
    x = make("inpaint", h=4, e=2, k=3)
    cmds, _, prefixes = drive(x, [(0, [3, 6, 9, 12]), (4, [-50, -50, 15, 18])], 12)
    np.testing.assert_allclose(cmds[:, 0], np.arange(1, 13))
    np.testing.assert_allclose(prefixes[1][0][:, 0], [9, 12, 12, 12])


def test_naive_async_returns_the_same_prefix_without_using_it():
    plan = [(1, [10, 20, 30, 40]), (3, [100, 200, 300, 400])]
    _, _, naive = drive(make("naive_async"), plan, 5)
    np.testing.assert_allclose(naive[1][0][:, 0], [30, 40, 40, 40])
    np.testing.assert_array_equal(naive[1][1], [1, 1, 0, 0])


def test_temporal_ensemble_weights_match_a_hand_computation():
    rng = np.random.default_rng(0)
    h, m = 5, 0.3
    chunks = rng.normal(size=(12, h, 2))
    x = _core.ChunkExecutor(2, horizon=h, interp=1, mode="temporal_ensemble", ensemble_m=m)
    assert x.exec_horizon == 1
    x.reset([0.0, 0.0])
    got = []
    for t in range(12):
        assert x.needs_inference()
        mask = x.begin_inference(0).mask
        assert not mask.any()
        x.deliver_chunk(chunks[t])
        got.append(x.tick())
    for t in range(12):
        # Chunks begun at s = max(0, t - h + 1) .. t cover tick t with step t - s (k = 1: the
        # chunk's step j is used at its own tick j); i = 0 for the oldest.
        owners = list(range(max(0, t - h + 1), t + 1))
        w = np.exp(-m * np.arange(len(owners)))
        vals = np.array([chunks[s][t - s] for s in owners])
        np.testing.assert_allclose(got[t], (w[:, None] * vals).sum(0) / w.sum(), atol=1e-12)


def test_temporal_ensemble_with_latency_uses_only_arrived_chunks():
    x = make("temporal_ensemble", h=3, k=2, ensemble_m=0.0)
    assert x.max_latency_ticks == 4
    plan = [(3, [2, 4, 6]), (3, [20, 40, 60]), (3, [0, 0, 0])]
    cmds, starts, _ = drive(x, plan, 6)
    assert starts == [0, 2, 4]
    # Nothing arrived before tick 3: hold 0. Tick 5: mean of chunk 0 (6) and chunk 1 (40).
    np.testing.assert_allclose(cmds[:, 0], [0, 0, 0, 4, 5, 23])


def test_temporal_ensemble_default_m_weights_oldest_most():
    x = make("temporal_ensemble", h=2, k=1)
    assert x.ensemble_m == 0.01
    cmds, _, _ = drive(x, [(0, [0.0, 1.0]), (0, [0.0, 0.0])], 2)
    w1 = math.exp(-0.01)
    # Tick 1: old chunk says 1 (weight 1), new chunk says 0 (weight e^-0.01).
    assert cmds[1, 0] == pytest.approx(1.0 / (1.0 + w1), abs=1e-12)
    assert cmds[1, 0] > 0.5


# ------------------------------------------------------------------------- latency limits
@pytest.mark.parametrize("mode", ["naive_async", "inpaint"])
def test_async_latency_above_the_buffer_is_rejected(mode):
    x = _core.ChunkExecutor(7, mode=mode)
    x.reset(np.zeros(7))
    with pytest.raises(ValueError, match=r"46 ticks exceeds the .* limit of 45 ticks"):
        x.begin_inference(46)
    assert x.needs_inference() and x.n_inferences == 0  # nothing changed
    x.begin_inference(45)
    # The smaller of E and H - E bounds it.
    assert _core.ChunkExecutor(1, horizon=30, exec_horizon=25, mode=mode).max_latency_ticks == 15
    assert _core.ChunkExecutor(1, horizon=30, exec_horizon=5, mode=mode).max_latency_ticks == 15


def test_temporal_ensemble_and_sync_limits():
    x = make("temporal_ensemble", h=30, k=3)
    assert x.max_latency_ticks == 87
    with pytest.raises(ValueError, match="limit of 87 ticks"):
        x.begin_inference(88)
    s = make("sync")
    assert s.max_latency_ticks is None
    s.begin_inference(10_000)
    s.deliver_chunk(np.ones((4, 1)))
    assert all(s.tick()[0] == 0.0 for _ in range(10_000))
    assert s.tick()[0] == 0.5
    with pytest.raises(ValueError, match="non-negative"):
        make("sync").begin_inference(-1)


# ----------------------------------------------------------------------------- bad inputs
@pytest.mark.parametrize(
    "chunk",
    [np.zeros((4, 2)), np.zeros(4), np.zeros((3, 1)), np.zeros((1, 4, 1)), [[0.0]] * 5],
)
def test_wrong_shape_chunk_raises(chunk):
    x = make("inpaint")
    x.begin_inference(1)
    with pytest.raises(ValueError, match=r"chunk: expected shape \(4, 1\)"):
        x.deliver_chunk(chunk)
    assert x.awaiting_chunk
    x.deliver_chunk(np.zeros((4, 1)))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_chunk_raises(bad):
    x = make("naive_async", dim=2)
    x.begin_inference(1)
    chunk = np.zeros((4, 2))
    chunk[2, 1] = bad
    with pytest.raises(ValueError, match=r"chunk\[2, 1\]"):
        x.deliver_chunk(chunk)
    with pytest.raises(_core.NonFiniteError):
        x.deliver_chunk(chunk)


def test_protocol_and_parameter_errors():
    x = _core.ChunkExecutor(1, horizon=6, exec_horizon=3, interp=1, mode="naive_async")
    with pytest.raises(ValueError, match="reset"):
        x.tick()
    x.reset([0.0])
    with pytest.raises(ValueError, match="an inference is due at tick 0"):
        x.tick()
    with pytest.raises(ValueError, match="no inference is awaiting"):
        x.deliver_chunk(np.zeros((6, 1)))
    x.begin_inference(2)
    with pytest.raises(ValueError, match="no inference is due"):
        x.begin_inference(0)
    x.tick()
    x.tick()
    with pytest.raises(ValueError, match="not delivered by tick 2"):
        x.tick()
    with pytest.raises(ValueError, match="exec_horizon must be 1"):
        _core.ChunkExecutor(7, exec_horizon=15, mode="temporal_ensemble")
    with pytest.raises(ValueError, match="mode"):
        _core.ChunkExecutor(7, mode="async")
    with pytest.raises(ValueError, match="exec_horizon"):
        _core.ChunkExecutor(7, horizon=10, exec_horizon=11)
    with pytest.raises(ValueError, match="ensemble_m"):
        _core.ChunkExecutor(7, mode="temporal_ensemble", ensemble_m=-1.0)
    with pytest.raises(ValueError):
        x.reset([0.0, 1.0])


def test_late_delivery_takes_effect_at_the_latency_tick():
    x = make("naive_async", h=6, e=3, k=1)
    x.begin_inference(2)
    assert x.tick()[0] == 0.0
    x.deliver_chunk(col([1, 2, 3, 4, 5, 6]))
    assert x.tick()[0] == 0.0
    assert x.tick()[0] == 3.0


# --------------------------------------------------------------------------- latency model
def test_latency_to_ticks_is_ceil_with_exact_multiples():
    assert [_core.latency_to_ticks(s, DT) for s in (0.0, 0.1, 0.2, 0.3, 0.4)] == [
        0,
        6,
        12,
        18,
        24,
    ]
    assert _core.latency_to_ticks(0.201, DT) == 13
    assert _core.latency_to_ticks(1e-4, DT) == 1
    for bad in (-0.01, math.nan, math.inf):
        with pytest.raises(ValueError):
            _core.latency_to_ticks(bad, DT)
    with pytest.raises(ValueError, match="dt"):
        _core.latency_to_ticks(0.1, 0.0)


@pytest.mark.parametrize(
    "factory",
    [
        lambda s: _core.LatencyModel.uniform(0.1, 0.3, seed=s),
        lambda s: _core.LatencyModel.normal(0.2, 0.05, 0.1, 0.3, seed=s),
        lambda s: _core.LatencyModel.lognormal(0.2, 0.3, 0.05, 0.4, seed=s),
    ],
)
def test_latency_model_seeding_is_deterministic(factory):
    a, b, c = factory(5), factory(5), factory(6)
    xa = [a.sample() for _ in range(500)]
    assert xa == [b.sample() for _ in range(500)]
    assert xa != [c.sample() for _ in range(500)]
    lo, hi = a.params[-2:] if a.kind != "uniform" else a.params
    assert all(lo <= v <= hi for v in xa)
    assert abs(np.mean(xa) - 0.2) < 0.02
    a.reseed(5)
    ticks = [a.sample_ticks(DT) for _ in range(20)]
    assert ticks == [_core.latency_to_ticks(v, DT) for v in xa[:20]]
    d = a.copy()
    assert d.sample() == a.sample()  # same state, independent generator
    assert a.seed == 5 and "seed=5" in repr(a)


def test_latency_model_fixed_and_invalid():
    m = _core.LatencyModel.fixed(0.2)
    assert (m.kind, m.params) == ("fixed", [0.2])
    assert [m.sample_ticks(DT) for _ in range(3)] == [12, 12, 12]
    for bad in (
        lambda: _core.LatencyModel.fixed(-0.1),
        lambda: _core.LatencyModel.uniform(0.3, 0.1),
        lambda: _core.LatencyModel.normal(0.2, -0.1, 0.0, 1.0),
        lambda: _core.LatencyModel.lognormal(0.0, 0.1, 0.0, 1.0),
        lambda: _core.LatencyModel.uniform(0.0, math.inf),
    ):
        with pytest.raises(ValueError):
            bad()


# ---------------------------------------------------------------------------------- jerk
def test_motion_jerk_of_a_cubic():
    t = np.arange(10) * DT
    p = np.stack([2.0 * t**3, np.zeros_like(t), np.zeros_like(t)], axis=1)
    mean, peak = motion_jerk(p, DT)
    assert mean == pytest.approx(12.0, rel=1e-6) and peak == pytest.approx(12.0, rel=1e-6)
    two_arms = np.stack([p, 0.5 * p], axis=1)
    assert motion_jerk(two_arms, DT)[0] == pytest.approx(9.0, rel=1e-6)
    assert math.isnan(motion_jerk(p[:3], DT)[0])


# --------------------------------------------------------------------------------- runner
STEPS = 150


class LinePolicy:
    """Plans a straight line at constant speed toward a fixed target from the last command
    (or execution) in the observation; in inpaint mode it continues from the committed prefix
    and keeps the committed rows."""

    def __init__(self, target, speed=0.05, source="command", horizon=30, model_dt=3 * DT):
        self.target = np.asarray(target, dtype=np.float64)
        self.step = speed * model_dt
        self.source = source
        self.horizon = horizon
        self.calls = 0
        self.resets = 0
        self.prefixes: list = []

    def reset(self, env, obs, info):
        self.resets += 1

    def __call__(self, obs, prefix=None, mask=None):
        self.calls += 1
        self.prefixes.append(None if prefix is None else (prefix.copy(), mask.copy()))
        n_c = 0 if mask is None else int(mask.sum())
        cur = (prefix[n_c - 1] if n_c else obs[self.source][-1]).copy()
        out = np.empty((self.horizon, cur.size))
        for j in range(self.horizon):
            if j < n_c:
                out[j] = prefix[j]
                continue
            delta = self.target[:3] - cur[:3]
            dist = float(np.linalg.norm(delta))
            cur[:3] = self.target[:3] if dist <= self.step else cur[:3] + delta * self.step / dist
            out[j] = cur
        return out


@pytest.fixture(scope="module")
def env():
    e = gym.make(PLUG_CLEAR, max_episode_steps=STEPS)
    yield e
    e.close()


@pytest.fixture(scope="module")
def target(env):
    _, info = env.reset(seed=0)
    t = np.asarray(info["command"], dtype=np.float64).copy()
    t[:3] += [0.05, 0.05, -0.03]
    return t


@pytest.mark.parametrize(
    ("mode", "expected_inferences"),
    [
        ("sync", 3),  # period 45 + 6 ticks: 0, 51, 102
        ("naive_async", 4),  # 0, 45, 90, 135
        ("temporal_ensemble", 50),  # every 3 ticks
        ("inpaint", 4),
    ],
)
def test_runner_episode_every_mode(env, target, mode, expected_inferences):
    policy = LinePolicy(target)
    runner = ChunkRunner(env, policy, mode=mode, latency=0.1)
    rep = runner.run_episode(3)
    assert isinstance(rep, EpisodeReport)
    assert rep.mode == mode and rep.seed == 3
    assert rep.steps == STEPS
    assert rep.n_inferences == expected_inferences == policy.calls
    assert rep.latency_ticks == [6] * expected_inferences and rep.mean_latency_ticks == 6.0
    assert math.isfinite(rep.jerk) and rep.jerk > 0 and rep.jerk_max >= rep.jerk
    assert set(rep.stages) == {"grasped", "aligned", "inserted"}
    assert rep.success is False and rep.unstable is False
    assert policy.resets == 1
    if mode == "inpaint":
        assert all(p is not None for p in policy.prefixes)
        prefix, mask = policy.prefixes[1]
        assert prefix.shape == (30, 7) and mask.tolist() == [1.0] * 2 + [0.0] * 28
    else:
        assert all(p is None for p in policy.prefixes)


def test_inpaint_is_smoother_than_naive_async(env, target):
    # A policy that plans from the lagging execution restarts behind the command at every
    # chunk: naive async jumps back, inpainting continues from the committed prefix.
    jerk = {}
    for mode in ("naive_async", "inpaint"):
        rep = ChunkRunner(env, LinePolicy(target, source="execution"), mode=mode).run_episode(0)
        jerk[mode] = rep.jerk
    assert jerk["inpaint"] < 0.5 * jerk["naive_async"], jerk


def test_runner_latency_model_replays_per_episode(env, target):
    model = _core.LatencyModel.uniform(0.05, 0.25, seed=0)
    r1 = ChunkRunner(env, LinePolicy(target), mode="naive_async", latency=model, seed=1)
    a = r1.run_episode(7)
    r1.run_episode(8)
    b = r1.run_episode(7)
    assert a.latency_ticks == b.latency_ticks and a.jerk == b.jerk
    assert len(set(a.latency_ticks)) > 1
    assert all(3 <= d <= 15 for d in a.latency_ticks)
    c = ChunkRunner(env, LinePolicy(target), mode="naive_async", latency=model, seed=2)
    assert c.run_episode(7).latency_ticks != a.latency_ticks
    assert model.seed == 0  # the runner works on a copy


def test_runner_rejects_latency_above_the_limit(env, target):
    runner = ChunkRunner(env, LinePolicy(target), mode="inpaint", latency=0.8)
    with pytest.raises(ValueError, match=r"0\.8000 s = 48 ticks exceeds the inpaint limit"):
        runner.run_episode(0)
    with pytest.raises(ValueError, match="exec_horizon must be 1"):
        ChunkRunner(env, LinePolicy(target), mode="temporal_ensemble", exec_horizon=15)
    with pytest.raises(ValueError, match="mode"):
        ChunkRunner(env, LinePolicy(target), mode="async")
    with pytest.raises(TypeError, match="latency"):
        ChunkRunner(env, LinePolicy(target), latency="fast")
    with pytest.raises(TypeError):
        ChunkRunner(env, 42)


def test_runner_bad_chunk_from_policy_raises_value_error(env):
    runner = ChunkRunner(env, lambda obs: np.full((30, 7), np.nan), mode="sync")
    with pytest.raises(ValueError, match="chunk"):
        runner.run_episode(0)
    runner = ChunkRunner(env, lambda obs: np.zeros((29, 7)), mode="sync")
    with pytest.raises(ValueError, match="shape"):
        runner.run_episode(0)


@pytest.mark.parametrize("mode", ["naive_async", "inpaint"])
def test_measured_latency_excludes_warm_up(env, target, mode, monkeypatch):
    import itertools

    from ec2c_gym.chunking import runner as runner_module

    # The runner's clock advances 10 ms a reading, so that a loaded machine cannot stretch a
    # trivial call past the model's latency.
    clock = itertools.count(0.0, 0.01)
    monkeypatch.setattr(runner_module.time, "perf_counter", lambda: next(clock))
    runner = ChunkRunner(env, LinePolicy(target), mode=mode, latency=0.1, measure_latency=True)
    rep = runner.run_episode(0)
    # A trivial policy takes well under a tick: measured calls count 1 tick (ceil). The first
    # call is warm-up, so its inference gets the model's 6 ticks; in inpaint mode the second
    # inference also does (its estimate would come from the warm-up call).
    model_ticks = 2 if mode == "inpaint" else 1
    assert rep.latency_ticks[:model_ticks] == [6] * model_ticks
    assert all(1 <= d <= 6 for d in rep.latency_ticks[model_ticks:])
    assert rep.n_inferences == 4


class FakeLeRobotPolicy:
    """Duck-typed stand-in for a LeRobot PreTrainedPolicy (no torch needed)."""

    def __init__(self, chunk):
        self.chunk = chunk
        self.batches: list = []
        self.n_reset = 0

    def reset(self):
        self.n_reset += 1

    def predict_action_chunk(self, batch):
        self.batches.append(batch)
        return self.chunk[None]  # (1, H, D)


def test_lerobot_adapter_with_a_fake_policy(env):
    _, info = env.reset(seed=0)
    hold = np.tile(np.asarray(info["command"]), (30, 1))
    fake = FakeLeRobotPolicy(hold)
    with pytest.warns(UserWarning, match="without normalisation"):
        assert isinstance(as_chunk_policy(fake), LeRobotPolicyAdapter)
    with pytest.warns(UserWarning, match="without normalisation"):
        runner = ChunkRunner(env, fake, mode="inpaint", latency=0.05)
    rep = runner.run_episode(0)
    assert rep.n_inferences == 4 and fake.n_reset == 1
    batch = fake.batches[0]
    assert batch["observation.state"].shape == (1, env.observation_space["state"].shape[0])
    assert batch["observation.environment_state"].shape == (1, env.unwrapped.task.task_state_dim)
    assert batch["observation.command_prefix"].shape == (1, 30, 7)
    assert batch["observation.command_prefix_mask"].shape == (1, 30)
    assert batch["observation.command_prefix_mask"][0, :1].tolist() == [1.0]
    # Holding the reset command is as smooth as the servo allows.
    assert rep.jerk < 5.0
    adapter = LeRobotPolicyAdapter(fake, task="insert the plug")
    out = adapter({"state": np.zeros(3)})
    assert out.shape == (30, 7) and out.dtype == np.float64
    assert fake.batches[-1]["task"] == ["insert the plug"]
    assert "observation.command_prefix" not in fake.batches[-1]
    with pytest.raises(TypeError):
        LeRobotPolicyAdapter(object())


def test_runner_rejects_vector_envs():
    venv = gym.vector.SyncVectorEnv([lambda: gym.make("CartPole-v1")])
    try:
        with pytest.raises(TypeError, match="vector"):
            ChunkRunner(venv, lambda obs: None)
    finally:
        venv.close()


def test_modes_constant():
    assert MODES == ("sync", "naive_async", "temporal_ensemble", "inpaint")


def test_switch_jumps_measure_the_step_where_a_chunk_takes_effect():
    from ec2c_gym.chunking.report import switch_jumps

    c = np.zeros((20, 1, 3))
    c[12:, 0, 0] = 0.004  # a 4 mm step at tick 11 -> 12
    # Inferences at ticks 0 and 9 with latency 2: the second switches at tick 11.
    mean, top, first = switch_jumps(c, [0, 9], [2, 2], interp=3)
    assert mean == pytest.approx(4.0) and top == pytest.approx(4.0) and first == top
    # The same step outside the model step after the switch is not a switch jump.
    mean, _, _ = switch_jumps(c, [0, 3], [2, 2], interp=3)
    assert mean == 0.0
    # Two switches: the first is reported on its own as well.
    mean, top, first = switch_jumps(c, [0, 3, 9], [2, 2, 2], interp=3)
    assert first == 0.0 and top == pytest.approx(4.0) and mean == pytest.approx(2.0)
    assert all(np.isnan(switch_jumps(c, [0], [2], interp=3)))  # no switch
