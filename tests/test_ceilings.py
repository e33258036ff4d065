"""The observation-only view and the ceilings study: beliefs are the truth where the observation
is exact, never the truth where it is not, and the ceilings table holds every id and column."""

from __future__ import annotations

import json
import shlex

import gymnasium as gym
import numpy as np
import pytest
from cli_run import run_cli
from readme_blocks import doc_blocks

import ec2c_gym
from ec2c_gym.chunking.planner import ObservedStart, OperatorChunkPolicy, operator_chunk_runner
from ec2c_gym.chunking.report import EVAL_SEED_START
from ec2c_gym.envs.beliefs import BeliefView
from ec2c_gym.envs.episode import run_episode
from ec2c_gym.envs.registry import CONVEYOR_SORT, MICROWAVE, PLUG_BLIND, PLUG_CLEAR, TOSS, WIPE
from ec2c_gym.operators import make_operator, rollout
from ec2c_gym.operators.observed import ObservationOnly
from ec2c_gym.studies.ceilings import CEILINGS, markdown
from ec2c_gym.tasks.wipe import CONTACT_GAP_M, TOP_Z

#: Per task, what its operator reads through the view's accessors, with the tolerance a belief
#: meets under exact perception (the true xpos and site_xpos lag qpos by a substep: 0.4 mm for
#: the prong tips, a few mm for the flying cube).
READS = {
    PLUG_CLEAR: (
        lambda t, d, r: np.r_[t.plug_pose(d), t.hole_centre(r), t.socket_yaw(r)],
        lambda t, d, r: t.prong_tips(d).ravel(),
    ),
    CONVEYOR_SORT: (
        lambda t, d, r: t.object_position(d),
        lambda t, d, r: np.r_[t.belt_velocity(d)],
    ),
    WIPE: (
        lambda t, d, r: np.zeros(1),
        # The body believed upright (it tilts by a fraction of a mm when pressed); the remaining
        # fraction spread over all 48 cells: within half a cell.
        lambda t, d, r: np.r_[t.body_pose(d), t.body_rotation(d).ravel(), t.fraction_erased(r)],
    ),
    TOSS: (
        lambda t, d, r: np.r_[t.cube_quaternion(d), t.bin_centre(r)],
        lambda t, d, r: t.cube_position(d),
    ),
    MICROWAVE: (
        lambda t, d, r: np.r_[t.door_angle(d), float(t.latched(d))],
        lambda t, d, r: np.r_[t.object_position(d), d.xpos[t.button_body]],
    ),
}
TOLERANCE = {PLUG_CLEAR: 1e-3, CONVEYOR_SORT: 1e-3, WIPE: 1 / 96, TOSS: 1e-2, MICROWAVE: 2e-3}


@pytest.mark.parametrize("env_id", list(READS))
def test_beliefs_are_the_truth_under_exact_perception(env_id):
    env = gym.make(env_id, perception="exact")
    u, view = env.unwrapped, BeliefView(env)
    exact, close = READS[env_id]
    worst = [0.0, 0.0]

    def check(_o, _i, _a, obs, _info):
        view.observe(obs)
        for i, read in enumerate((exact, close)):
            truth, belief = read(u.task, u.data, u.record), read(u.task, view.data, view.record)
            worst[i] = max(worst[i], float(np.abs(truth - belief).max()))

    obs, _ = env.reset(seed=7)
    view.observe(obs, first=True)
    assert run_episode(env, make_operator(env_id), 7, on_step=check).success
    assert worst[0] < 1e-9 and worst[1] <= TOLERANCE[env_id], worst


def test_beliefs_are_estimates_not_the_truth_under_the_camera():
    env = gym.make(PLUG_BLIND)
    u, view = env.unwrapped, BeliefView(env)
    obs, _ = env.reset(seed=3)
    view.observe(obs, first=True)
    t, s = u.task, u.task.perceived(obs)
    assert not np.allclose(s[:10], obs["task_state"][:10])  # the hand moved the estimates
    np.testing.assert_allclose(t.plug_pose(view.data)[:3], s[:3])
    np.testing.assert_allclose(t.hole_centre(view.record), s[7:10])
    assert np.abs(t.plug_pose(view.data)[:3] - t.plug_pose(u.data)[:3]).max() > 1e-4
    # The view copies nothing by reference: wrecking the truth leaves the beliefs as they were.
    before = t.prong_tips(view.data).copy()
    u.data.qpos[:] = 0.0
    np.testing.assert_array_equal(t.prong_tips(view.data), before)


def test_once_seen_clearly_plugblinds_believed_holes_are_the_truth_under_exact_perception():
    # The plug rests in its holder below the faceplate's height, within the occlusion: the
    # holes are first seen clearly when it is carried over the socket. From then on the belief
    # keeps them, also while the observation's estimate carries the blind error.
    env = gym.make(PLUG_BLIND, perception="exact")
    u, view = env.unwrapped, BeliefView(env)
    seen_clearly, occluded, worst = False, 0, 0.0

    def check(_o, _i, _a, obs, _info):
        nonlocal seen_clearly, occluded, worst
        view.observe(obs)
        truth = u.task.hole_centre(u.record)
        off = float(np.abs(obs["task_state"][7:10] - truth).max())
        seen_clearly = seen_clearly or off < 1e-12
        if seen_clearly:
            occluded += off > 0.002
            worst = max(worst, float(np.abs(u.task.hole_centre(view.record) - truth).max()))

    obs, _ = env.reset(seed=7)
    view.observe(obs, first=True)
    assert run_episode(env, make_operator(PLUG_BLIND), 7, on_step=check).success
    assert seen_clearly and occluded > 30 and worst < 1e-12, (occluded, worst)


def _plug_over_the_holes(obs, height_m, shift_m):
    """``obs`` with the plug estimated ``height_m`` above the holes and the hole estimate moved
    by ``shift_m`` along x (an occluded view's error)."""
    over = {k: np.array(v) for k, v in obs.items()}
    state = over["task_state"]
    state[0:2] = state[7:9]
    state[2] = state[9] + height_m
    state[3:7] = (1.0, 0.0, 0.0, 0.0)
    state[7] += shift_m
    return over


@pytest.mark.parametrize("env_id", [PLUG_BLIND, PLUG_CLEAR])
def test_the_blind_observer_keeps_the_holes_it_saw_clearly(env_id):
    env = gym.make(env_id, perception="exact")
    u, view = env.unwrapped, BeliefView(env)
    obs, _ = env.reset(seed=5)
    view.observe(_plug_over_the_holes(obs, 0.08, 0.0), first=True)
    clear = obs["task_state"][7:10].copy()
    near = _plug_over_the_holes(obs, 0.03, 0.003)
    assert u.task.prong_tips_at(near["task_state"][:7])[:, 2].min() - clear[2] < 0.02
    view.observe(near)
    error = view.record.blind_error
    if env_id == PLUG_BLIND:
        # The socket stays where it was seen clearly; the plan's own view gets the difference.
        np.testing.assert_allclose(u.task.hole_centre(view.record), clear)
        np.testing.assert_allclose(error, (0.003, 0.0, 0.0), atol=1e-12)
    else:
        np.testing.assert_allclose(u.task.hole_centre(view.record), near["task_state"][7:10])
        assert not error.any()
    # Nothing kept from an earlier episode: a new first frame starts afresh.
    view.observe(near, first=True)
    np.testing.assert_allclose(u.task.hole_centre(view.record), near["task_state"][7:10])


def test_a_copied_observation_only_operator_keeps_its_own_memory():
    env = gym.make(PLUG_BLIND)
    op = ObservationOnly(make_operator(PLUG_BLIND))
    obs, info = env.reset(seed=5)
    op.reset(env, obs, info)
    assert not op.kept  # in its holder, the plug is within the occlusion
    op(_plug_over_the_holes(obs, 0.08, 0.0), info)
    twin = op.copy()
    assert twin.beliefs is op.beliefs and twin.kept is not op.kept
    np.testing.assert_array_equal(twin.kept["clear_holes"], op.kept["clear_holes"])
    before = twin.kept["clear_holes"].copy()
    op(_plug_over_the_holes(obs, 0.08, 0.01), info)  # seen clearly elsewhere: kept anew
    assert op.kept["clear_holes"][0] - before[0] > 0.009
    np.testing.assert_array_equal(twin.kept["clear_holes"], before)


def test_the_observation_only_planner_feels_plugblinds_jam_in_its_plans():
    # Seeds that the planner without the kept holes failed in sync (its plans put the socket
    # under the occluded estimate, so they never showed the jam): 9/20 of 900,000-900,019.
    env = gym.make(PLUG_BLIND)
    runner, policy = operator_chunk_runner(
        env, lambda: ObservationOnly(make_operator(PLUG_BLIND)), "sync", 0.1,
        start=ObservedStart(),
    )  # fmt: skip
    for seed in (900_000, 900_001):
        assert runner.run_episode(seed).success, seed
        assert policy._snaps is not None
        assert min(policy._snaps.items())[1].episode_stats()["corrections"] >= 1


def test_the_wipe_observer_feels_where_its_pad_meets_the_top():
    env = gym.make(WIPE)
    u, view = env.unwrapped, BeliefView(env)
    obs, _ = env.reset(seed=0)
    seen = view.observe(obs, first=True)
    assert u.task.believed_hidden(seen) == {}  # in the air: nothing felt
    pressing = {k: np.array(v) for k, v in obs.items()}
    pressing["execution"][-1, 2] = TOP_Z + CONTACT_GAP_M - 0.002  # the pad 2 mm lower
    pressing["command"][-1, 2] = pressing["execution"][-1, 2] - 0.010  # 10 mm below E: 15 N
    for _ in range(3):
        seen = view.observe(pressing)
    np.testing.assert_allclose(u.task.believed_hidden(seen)["pad_drop"], 0.002, atol=1e-12)
    assert len(seen.kept["pad_drop"]) == 3
    view.observe(obs)  # no press: no sample
    assert len(seen.kept["pad_drop"]) == 3


def test_the_planners_world_takes_the_felt_pad_drop_and_it_is_near_the_truth():
    # Seed 900,006 draws a 2.2 mm drop; the plans begin with the nominal pad and take the
    # felt one once the pad presses.
    env = gym.make(WIPE)
    u, start = env.unwrapped, ObservedStart()
    runner, policy = operator_chunk_runner(
        env, lambda: ObservationOnly(make_operator(WIPE)), "sync", 0.1, start=start
    )
    assert runner.run_episode(900_006).success
    felt = float(np.median(start.kept["pad_drop"]))
    assert len(start.kept["pad_drop"]) >= 5
    assert abs(felt - u.hidden_params["pad_drop"]) < 0.0007, felt
    plan = policy._plan_env.unwrapped
    assert plan.hidden_params == {**dict.fromkeys(u.hidden_params, 0.0), "pad_drop": felt}
    # The plan's pad sits where it was felt, the real one where it is.
    pad = u.task.pad
    shift = plan.model.geom_pos[pad, 2] - u.model.geom_pos[pad, 2]
    assert shift == pytest.approx(felt - u.hidden_params["pad_drop"], abs=1e-12)


def test_observed_info_holds_only_what_the_observation_shows():
    for env_id, has_force in ((WIPE, True), (CONVEYOR_SORT, False)):
        env = gym.make(env_id)
        obs, _ = env.reset(seed=0)
        view = BeliefView(env)
        view.observe(obs, first=True)
        info = view.info
        assert ("tcp_wrench" in info) == has_force
        np.testing.assert_array_equal(info["command"], obs["command"][-1])
        np.testing.assert_array_equal(info["execution"], obs["execution"][-1])


def test_observation_only_needs_the_ec_observation():
    env = gym.make(WIPE, obs_mode="E")
    with pytest.raises(ValueError, match="obs_mode 'EC'"):
        rollout(env, ObservationOnly(make_operator(WIPE)), 0, record=False)


@pytest.mark.parametrize("env_id", [PLUG_CLEAR, CONVEYOR_SORT, TOSS])
def test_exact_observation_only_operator_succeeds_where_the_privileged_one_does(env_id):
    env = gym.make(env_id, perception="exact")
    for seed in (1_000_000, 1_000_001):
        privileged = rollout(env, make_operator(env_id), seed, record=False).success
        observed = rollout(env, ObservationOnly(make_operator(env_id)), seed, record=False)
        assert observed.success == privileged, seed


@pytest.mark.slow
@pytest.mark.parametrize("env_id", [WIPE, MICROWAVE])
def test_exact_observation_only_operator_succeeds_on_the_slow_tasks(env_id):
    env = gym.make(env_id, perception="exact")
    for seed in (1_000_000, 1_000_001):
        assert rollout(env, ObservationOnly(make_operator(env_id)), seed, record=False).success


def test_observed_start_plans_on_the_beliefs():
    env = gym.make(CONVEYOR_SORT)
    u = env.unwrapped
    policy = OperatorChunkPolicy(lambda: ObservationOnly(make_operator(CONVEYOR_SORT)))
    policy.start = ObservedStart()
    obs, info = env.reset(seed=2, options={"heavy": True})
    policy.reset(env, obs, info)
    plan = policy._plan_env
    t = u.task
    np.testing.assert_allclose(t.object_position(plan.data), t.perceived(obs)[:3])
    assert not plan.record.heavy  # resting on the belt: nothing shows the mass yet
    assert not np.any(plan.get_state().noise)
    chunk = policy(obs)
    assert chunk.shape == (30, 7) and np.isfinite(chunk).all()


def test_held_out_seeds_are_beyond_every_training_seed():
    """The ceilings and the learned policies share one rule (``chunking.report``), and its
    seeds lie beyond the studies' training and recording seeds."""
    from ec2c_gym.studies import ceilings
    from ec2c_gym.studies.tables import PAYLOAD_SEED

    assert ceilings.EVAL_SEED_START is EVAL_SEED_START
    assert EVAL_SEED_START > PAYLOAD_SEED + 1_000


def test_the_table_has_every_id_and_ceiling():
    cells = [
        {"row": env_id, "column": c.label, "text": f"{i}/2 [0.00, 1.00]"}
        for env_id in ec2c_gym.REGISTRY
        for i, c in enumerate(CEILINGS)
    ]
    text = markdown(cells, 2, 60.0)
    header = next(line for line in text.splitlines() if line.startswith("| |"))
    assert [h.strip() for h in header.strip("|").split("|")][1:] == [c.label for c in CEILINGS]
    for env_id in ec2c_gym.REGISTRY:
        assert f"| {env_id} | 0/2" in text
    assert text.startswith("## ceilings: ") and "Expected before the run (" in text


@pytest.mark.parametrize(
    "args",
    [
        ("reproduce", "ceilings", "--episodes", "0"),
        ("reproduce", "ceilings", "--episodes", "ten"),
        ("reproduce", "ceilings", "--seeds", "2"),
        ("reproduce", "ceilings", "--policy", "act"),
        ("reproduce", "main_results", "--episodes", "5"),
        ("reproduce", "ceilings", "--jobs", "0"),
        ("reproduce", "main_results", "--jobs", "2"),
    ],
)
def test_bad_ceilings_arguments_exit_2_with_one_line(args):
    proc = run_cli(*args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0], proc.stderr


def test_an_interrupted_ceilings_run_resumes_from_its_finished_cells(tmp_path, monkeypatch):
    """Finished cells are kept under ceilings_cells/: a rerun runs only the missing ones and
    the table reads the kept flags."""
    from ec2c_gym.studies import ceilings as study

    calls = []

    def fake(env_id, ceiling, seeds):
        calls.append((env_id, ceiling.label))
        return [env_id == PLUG_CLEAR] * len(seeds)

    monkeypatch.setattr(study, "run_ceiling", fake)
    study.ceilings(tmp_path, episodes=3, progress=False)
    assert len(calls) == len(ec2c_gym.REGISTRY) * len(CEILINGS)
    kept = sorted((tmp_path / "ceilings_cells").glob("*.json"))
    assert len(kept) == len(calls)
    kept[0].unlink()
    calls.clear()
    text = study.ceilings(tmp_path, episodes=3, progress=False)
    assert len(calls) == 1
    assert text.count("3/3 [") == len(CEILINGS)  # PlugClear's row, from kept and rerun cells


@pytest.mark.slow
def test_the_docs_ceilings_recipe_writes_the_table(tmp_path):
    (recipe,) = doc_blocks("bash", "ec2c-gym reproduce ceilings")
    argv = shlex.split(recipe.strip().splitlines()[0])
    assert argv[:3] == ["ec2c-gym", "reproduce", "ceilings"], argv
    proc = run_cli(
        *argv[1:], "--quick", "--episodes", "1", "--jobs", "2", "--out", "out", cwd=tmp_path
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    record = json.loads((tmp_path / "out" / "ceilings.json").read_text())
    assert {(c["row"], c["column"]) for c in record["cells"]} == {
        (e, c.label) for e in ec2c_gym.REGISTRY for c in CEILINGS
    }
    assert min(record["seeds"]) >= 1_000_000
    privileged = {
        c["row"]: c["counts"][0] for c in record["cells"] if c["column"] == CEILINGS[0].label
    }
    assert privileged[PLUG_CLEAR] == 1 and privileged[WIPE] == 1
    assert (tmp_path / "out" / "ceilings.md").read_text().startswith("## ceilings: ")


def test_the_observation_only_recipe_runs_as_written(capsys):
    (block,) = doc_blocks("python", "observation-only ConveyorSort:")
    exec(compile(block, "docs/operators.md", "exec"), {})
    assert capsys.readouterr().out.strip() == "observation-only ConveyorSort: True"


def test_a_column_at_another_setting_runs_once_and_is_kept_beside_the_table(tmp_path, monkeypatch):
    from ec2c_gym.studies import ceilings as study

    counts = study.ceiling_at(tmp_path, TOSS, "observed chunked sync", 1, latency=0.2)
    assert counts in ((0, 1), (1, 1))
    files = sorted(p.name for p in (tmp_path / "ceilings_cells").iterdir())
    rev = f"r{study.REVISION}"
    assert files == [f"{TOSS}__observed_chunked_sync__latency=0.2__{EVAL_SEED_START}_1__{rev}.json"]
    with pytest.raises(study.CeilingsError, match="episodes"):
        study.ceiling_at(tmp_path, TOSS, "observed chunked sync", 0)

    def no_rerun(*args, **kwargs):
        raise AssertionError("a kept cell is not run again")

    monkeypatch.setattr(study, "run_ceiling", no_rerun)
    assert study.ceiling_at(tmp_path, TOSS, "observed chunked sync", 1, latency=0.2) == counts
    # The table's own setting keeps the names its cells always had.
    seeds = [EVAL_SEED_START]
    plain = study._cell_path(tmp_path, TOSS, CEILINGS[5], seeds, {}, study.LATENCY_S)
    assert plain.name == f"{TOSS}__observed_chunked_sync__{EVAL_SEED_START}_1__{rev}.json"
    keyed = study._cell_path(tmp_path, PLUG_CLEAR, CEILINGS[1], seeds, {"prong_chamfer": 0.0})
    setting = "prong_chamfer=0"  # a number as :g writes it
    assert keyed.name == f"{PLUG_CLEAR}__observed_60_Hz__{setting}__{EVAL_SEED_START}_1__{rev}.json"
    with pytest.raises(study.CeilingsError, match="no ceilings column 'observed 30 Hz'"):
        study.ceiling_at(tmp_path, TOSS, "observed 30 Hz", 1)


def test_a_ceilings_table_of_another_revision_is_run_again_not_read(tmp_path, monkeypatch, capsys):
    """Under a learned table, the ceilings table's cells are read only when it was written by
    this REVISION of the operators and planner; an older one's (or one without a revision)
    are run again through ceiling_at, at the table's settings, and stderr says so; a file that
    is no ceilings table raises CeilingsError."""
    from ec2c_gym.studies import ceiling_row as study
    from ec2c_gym.studies.ceilings import REVISION, CeilingsError
    from ec2c_gym.studies.tables import TABLES, Budget

    table = TABLES["horizon_ablation"](Budget(quick=True))
    tasks = {c.trial.policy.demos.env_id for r in table.rows for c in r.cells}
    cells = [
        {"row": env_id, "column": column, "counts": [7], "episodes": [9]}
        for env_id in tasks
        for column in ("observed 60 Hz", "observed chunked sync", "observed chunked inpaint")
    ]
    calls = []

    def run(out, env_id, label, episodes, kwargs, latency):
        calls.append((env_id, label, episodes))
        return 3, episodes

    monkeypatch.setattr(study, "ceiling_at", run)
    for revision, read in ((REVISION, "7/9"), (REVISION - 1, "3/9"), (None, "3/9")):
        calls.clear()
        record = {"revision": revision, "episodes": 9, "cells": cells}
        (tmp_path / "ceilings.json").write_text(json.dumps(record))
        row = study.ceiling_row(study.table_ceilings(table, tmp_path))
        assert read in row and ("7/9" in row) == (read == "7/9"), (revision, row)
        assert bool(calls) == (read == "3/9")
        assert all(episodes == 9 for *_, episodes in calls)
        assert ("ceilings revision" in capsys.readouterr().err) == (read == "3/9")
    (tmp_path / "ceilings.json").write_text(json.dumps({"revision": REVISION, "cells": cells}))
    with pytest.raises(CeilingsError, match=r"is not a ceilings table \(no 'episodes'\)"):
        study.table_ceilings(table, tmp_path)


def test_the_ceiling_row_names_modes_and_tasks_only_where_a_column_has_several():
    from ec2c_gym.studies.ceiling_row import ceiling_row

    one = {PLUG_CLEAR: {"60 Hz": (50, 50), "sync": (49, 50)}}
    two = {
        PLUG_CLEAR: {"60 Hz": (50, 50), "sync": (49, 50), "inpaint": (48, 50)},
        TOSS: {"60 Hz": None, "sync": None},
    }
    row = ceiling_row([one, two])
    assert row.endswith("| 50/50 · 49/50 | PlugClear 50/50 · sync 49/50 · inpaint 48/50; Toss - |")


def test_a_sweeps_figure_draws_each_tasks_chunked_ceilings_against_the_swept_value(
    tmp_path, monkeypatch
):
    """The contact-variation sweep's figure: per task's panel, its observed chunked ceiling at
    each variation as a dashed line (a missing cell a gap, a mode missing everywhere no line);
    the 60 Hz cell is not drawn; each panel draws its own task's."""
    from ec2c_gym.studies import figures
    from ec2c_gym.studies.reproduce import STUDIES
    from ec2c_gym.studies.tables import Budget

    table = STUDIES["sweep_contact_variation"](Budget(quick=True))
    tasks = list(dict.fromkeys(r.cells[0].trial.policy.demos.env_id for r in table.rows))
    ceilings = [
        {env_id: {"60 Hz": (50, 50), "sync": (10 * c, 50), "inpaint": None} for env_id in tasks}
        for c in range(4)
    ]
    ceilings[2][tasks[0]]["sync"] = None

    class Axes:
        def __init__(self):
            self.lines = []

        def plot(self, x, y, **style):
            self.lines.append((x, y, style))

    ax = Axes()
    figures._plot_ceilings(ax, table, ceilings, [0, 1, 2, 3], [tasks[0]])
    ((x, y, style),) = ax.lines
    assert x == list(table.x_values) and style["linestyle"] == "--"
    assert y[:2] + y[3:] == [0.0, 0.2, 0.6] and np.isnan(y[2])
    assert style["label"] == "ceiling: observed, chunked sync"
    drawn = []
    real = figures._plot_ceilings
    monkeypatch.setattr(figures, "_plot_ceilings", lambda *a: (drawn.append(a[4]), real(*a))[1])
    cells = [{"counts": [5], "episodes": [20]} for _ in range(len(table.rows) * 4)]
    figures.plot(table, cells, tmp_path / "sweep.png", ceilings)
    assert drawn == [[env_id] for env_id in tasks]
    assert (tmp_path / "sweep.png").stat().st_size > 5000
