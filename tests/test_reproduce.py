"""``ec2c-gym reproduce``: every table runs in its quick form, caches its work, and reads right."""

from __future__ import annotations

import datetime as dt
import json
import shlex
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from cli_run import run_cli
from readme_blocks import doc_blocks

from ec2c_gym.envs.registry import (
    CONVEYOR_SORT,
    MICROWAVE,
    PLUG_BLIND,
    PLUG_CLEAR,
    TOSS,
    WIPE,
    entry,
)
from ec2c_gym.studies import TABLES, Budget, Cell, Demos, Policy, Trial
from ec2c_gym.studies.ceilings import REVISION
from ec2c_gym.studies.cells import kwargs

pytestmark = [pytest.mark.lerobot, pytest.mark.slow, pytest.mark.xdist_group("reproduce")]

_ROOT = Path(__file__).parents[1]


@pytest.fixture(scope="module")
def quick_all(tmp_path_factory):
    """The reproduction recipe of docs/studies.md, quick: every table, one training seed."""
    (recipe,) = doc_blocks("bash", "ec2c-gym reproduce all")
    line = recipe.strip().splitlines()[0]
    argv = shlex.split(line)
    assert argv[:3] == ["ec2c-gym", "reproduce", "all"], line
    cwd = tmp_path_factory.mktemp("reproduce")
    proc = run_cli(*argv[1:], "--quick", cwd=cwd)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = cwd / argv[argv.index("--out") + 1]
    return cwd, argv, out, proc.stdout


@pytest.fixture(scope="module")
def quick_sweeps(quick_all):
    """The sweep recipe of docs/studies.md, quick, into the same cache."""
    cwd, _, out, _ = quick_all
    (recipe,) = doc_blocks("bash", "ec2c-gym reproduce sweeps")
    argv = shlex.split(recipe.strip().splitlines()[1])
    assert argv[:3] == ["ec2c-gym", "reproduce", "sweeps"]
    proc = run_cli(*argv[1:], "--quick", cwd=cwd)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


def _load(out, name):
    return json.loads((out / f"{name}.json").read_text())


def test_every_table_runs_and_prints_ours_beside_the_papers(quick_all):
    _, _, out, stdout = quick_all
    for name, build in TABLES.items():
        table = build(Budget(quick=True))
        record = _load(out, name)
        assert len(record["cells"]) == sum(len(r.cells) for r in table.rows)
        specs = [c for r in table.rows for c in r.cells]
        for cell, spec in zip(record["cells"], specs, strict=True):
            if "counts" in cell:
                (k,), (n,) = cell["counts"], cell["episodes"]
                assert 0 <= k <= n <= 2
            else:
                assert spec.read in ("jerk", "switch_jump_mm", "first_switch_jump_mm")
        assert (out / f"{name}.png").stat().st_size > 5000
        md = (out / f"{name}.md").read_text()
        assert f"## {name}" in md and "Expected before the run" in md and md in stdout
        for row in table.rows:
            assert f"| {row.label} |" in md
            for cell in row.cells:
                if cell.paper:
                    assert f"({cell.paper})" in md


def test_every_sweep_runs_and_is_plotted(quick_sweeps):
    from ec2c_gym.studies import SWEEPS

    for name, build in SWEEPS.items():
        table = build(Budget(quick=True))
        assert len(table.x_values) == len(table.columns) >= 2
        record = _load(quick_sweeps, name)
        assert len(record["cells"]) == len(table.rows) * len(table.columns)
        assert all(c["episodes"] == [2] for c in record["cells"])
        assert (quick_sweeps / f"{name}.png").stat().st_size > 5000


def test_a_sweep_records_at_each_value_when_the_value_changes_the_system():
    from ec2c_gym.studies.sweeps import sweep_belt_speed, sweep_latency

    speeds = sweep_belt_speed(Budget())
    demos = {c.trial.policy.demos for c in speeds.rows[0].cells}
    # The default speed is left out of its demonstrations' keywords (one cache entry with the
    # tables' cell); every other value is recorded with its own.
    default = entry(speeds.rows[0].cells[0].trial.policy.demos.env_id).keyword_defaults()
    seen = sorted(
        dict(d.env_kwargs).get("conveyor_speed", default["conveyor_speed"]) for d in demos
    )
    assert seen == list(speeds.x_values)
    latency = sweep_latency(Budget())
    assert len({c.trial.policy for c in latency.rows[0].cells}) == 1
    assert [c.trial.latency for c in latency.rows[0].cells] == list(latency.x_values)


def test_the_plot_takes_every_count_from_none_to_all(tmp_path):
    from ec2c_gym.studies.figures import plot
    from ec2c_gym.studies.sweeps import sweep_latency

    table = sweep_latency(Budget(quick=True))
    n_cells = len(table.rows) * len(table.columns)
    cells = [{"counts": [0], "episodes": [50]} for _ in range(n_cells)]
    # Every episode out of 10: the Wilson bound rounds to just below the rate.
    cells[0] = {"counts": [10], "episodes": [10]}
    plot(table, cells, tmp_path / "plot.png")
    assert (tmp_path / "plot.png").stat().st_size > 5000


def test_a_second_run_only_reads_the_cache(quick_all):
    cwd, argv, out, _ = quick_all
    before = {n: (out / f"{n}.md").read_text() for n in TABLES}
    worked = {n: _load(out, n)["work_seconds"] for n in TABLES}
    proc = run_cli(*argv[1:], "--quick", cwd=cwd)
    assert proc.returncode == 0, proc.stderr[-3000:]
    for name in TABLES:
        record = _load(out, name)
        assert record["work_done"] == {"record": 0, "train": 0, "evaluate": 0}
        # The time of the runs that did the work survives a rerun from the cache.
        assert record["work_seconds"] == worked[name]
        strip = lambda md: md.split("Took")[0]  # noqa: E731
        assert strip((out / f"{name}.md").read_text()) == strip(before[name])
    assert max(worked.values()) > 0


def test_the_tasks_ceilings_are_shown_under_a_table_when_measured(quick_all, tmp_path):
    """With ``<out>/ceilings.json`` (``reproduce ceilings``) a row under the table gives, per
    column, the observed operator's 60 Hz and chunked ceilings of each task and mode in it."""
    import shutil

    from ec2c_gym.studies import reproduce

    _, _, out, _ = quick_all
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    counts = [
        (PLUG_CLEAR, "observed 60 Hz", 47),
        (PLUG_CLEAR, "observed chunked sync", 26),
        (PLUG_BLIND, "observed 60 Hz", 45),
        (PLUG_BLIND, "observed chunked sync", 23),
        (CONVEYOR_SORT, "observed chunked inpaint", 4),
    ]
    cells = [{"row": r, "column": c, "counts": [k], "episodes": [50]} for r, c, k in counts]
    record = {"revision": REVISION, "episodes": 50, "cells": cells}
    (copy / "ceilings.json").write_text(json.dumps(record))
    result = reproduce("horizon_ablation", copy, quick=True, progress=False)
    assert result.markdown.count("| ceiling (observed operator") == 1
    # Its rows are tasks: each column names them, with the mode their rows run.
    per_column = "PlugClear 47/50 · 26/50; PlugBlind 45/50 · 23/50; ConveyorSort - · 4/50"
    assert f"| {per_column} | {per_column} |" in result.markdown
    assert "ceiling" not in (out / "horizon_ablation.md").read_text()


def test_a_sweeps_ceiling_row_is_measured_at_each_columns_setting(quick_sweeps, tmp_path):
    """A column whose evaluation changes the env (a swept keyword) shows the ceilings at that
    setting, run on the table's held-out seeds; the default's column reads the table."""
    import shutil

    from ec2c_gym.studies import reproduce

    copy = tmp_path / "out"
    shutil.copytree(quick_sweeps, copy)
    cells = [
        {"row": env_id, "column": column, "counts": [7], "episodes": [9]}
        for env_id in (PLUG_CLEAR, PLUG_BLIND)
        for column in ("observed 60 Hz", "observed chunked sync")
    ]
    record = {"revision": REVISION, "episodes": 1, "cells": cells}
    (copy / "ceilings.json").write_text(json.dumps(record))
    result = reproduce("sweep_prong_chamfer", copy, quick=True, progress=False)
    row = next(line for line in result.markdown.splitlines() if line.startswith("| ceiling"))
    columns = row.split(" | ")[1:]
    assert "7/9" in columns[2] and "7/9" not in columns[0] + columns[1] + columns[3]
    # A quick table's own cells at its quick episodes, whatever the ceilings table ran.
    assert all(column.count("/2") == 4 for column in (columns[0], columns[1], columns[3]))
    kept = [p.name for p in (copy / "ceilings_cells").iterdir()]
    assert len(kept) == 12 and all("prong_chamfer=" in name for name in kept)


def test_several_training_seeds_pool_their_counts(quick_all):
    """The several-seed recipe of docs/studies.md, quick, over the one-seed run's cache."""
    cwd, _, out, _ = quick_all
    (recipe,) = doc_blocks("bash", "ec2c-gym reproduce all")
    argv = shlex.split(recipe.strip().splitlines()[2])
    assert argv[:3] == ["ec2c-gym", "reproduce", "dynamic_tasks"], argv
    seeds = int(argv[argv.index("--seeds") + 1])
    assert seeds > 1
    single = _load(out, "dynamic_tasks")["cells"]
    proc = run_cli(*argv[1:], "--quick", cwd=cwd)
    assert proc.returncode == 0, proc.stderr[-3000:]
    record = _load(out, "dynamic_tasks")
    policies = {t.policy for t in TABLES["dynamic_tasks"](Budget(quick=True)).trials()}
    assert record["work_done"]["train"] == (seeds - 1) * len(policies)  # seed 0 cached
    for one, many in zip(single, record["cells"], strict=True):
        assert len(many["counts"]) == seeds and many["counts"][0] == one["counts"][0]
        k, n = sum(many["counts"]), sum(many["episodes"])  # the table shows the pooled count
        assert many["text"].startswith(f"{k}/{n}") and n == seeds * sum(one["episodes"])


def test_cache_folders_follow_the_settings(tmp_path):
    demos = Demos(PLUG_CLEAR, 3)
    policy = Policy(demos, "EC2C")
    assert policy.folder(tmp_path) == Policy(Demos(PLUG_CLEAR, 3), "EC2C").folder(tmp_path)
    assert policy.folder(tmp_path) != replace(policy, seed=1).folder(tmp_path)
    assert policy.folder(tmp_path) != replace(policy, io="E2C").folder(tmp_path)
    heavy = Demos(PLUG_CLEAR, 3, env_kwargs=kwargs(payload_mass=0.5))
    assert demos.folder(tmp_path) != heavy.folder(tmp_path)
    trial = Trial(policy)
    assert trial.folder(tmp_path) != replace(trial, latency=0.2).folder(tmp_path)
    assert trial.folder(tmp_path).parent == policy.folder(tmp_path)


def test_a_recording_revision_renames_that_tasks_cells_only(tmp_path, monkeypatch):
    from ec2c_gym.studies import cells

    plug, sort = Demos(PLUG_BLIND, 3), Demos(CONVEYOR_SORT, 3)
    before = [x.folder(tmp_path) for x in (plug, sort, Trial(Policy(plug, "EC2C")))]
    bumped = cells.RECORDING_REVISIONS[PLUG_BLIND] + 1
    revisions = {**cells.RECORDING_REVISIONS, PLUG_BLIND: bumped}
    monkeypatch.setattr(cells, "RECORDING_REVISIONS", revisions)
    after = [x.folder(tmp_path) for x in (plug, sort, Trial(Policy(plug, "EC2C")))]
    assert after[0] != before[0] and after[2] != before[2]  # the demos and what they made
    assert after[1] == before[1]  # another task's cache stays valid


def test_a_trial_evaluates_on_its_recordings_settings_unless_shifted():
    a = Demos(MICROWAVE, 3)
    b = Demos(MICROWAVE, 3, 100, kwargs(payload_mass=0.5))
    assert Trial(Policy(b, "EC2C")).eval_kwargs == {"payload_mass": 0.5}
    assert Trial(Policy(a, "EC2C")).eval_kwargs == {}
    shifted = Trial(Policy(a, "EC2C"), env_kwargs=kwargs(payload_mass=0.5))
    assert shifted.eval_kwargs == {"payload_mass": 0.5}
    both = Demos(MICROWAVE, parts=(a, b))
    assert both.total == 6 and Trial(Policy(both, "EC2C")).eval_kwargs == {}


def test_a_flow_trial_evaluates_on_the_vector_env_and_the_rest_one_env_at_a_time(
    tmp_path, monkeypatch
):
    """The study's evaluations batch where the measured speed-up is (the flow), not for the
    MLP, a memory or a stage start; the cache key does not depend on it."""
    from ec2c_gym.policies import evaluate as evaluate_module
    from ec2c_gym.studies.cells import Cache, eval_envs

    demos = Demos(MICROWAVE, 3)
    flow = Trial(Policy(demos, "EC2C", backbone="flow"), episodes=20)
    assert eval_envs(flow) == 8
    assert eval_envs(Trial(Policy(demos, "EC2C", backbone="flow"), episodes=3)) == 3
    assert eval_envs(Trial(Policy(demos, "EC2C"), episodes=20)) == 1
    assert eval_envs(Trial(Policy(demos, "EC2C", backbone="flow", memory=2), episodes=20)) == 1
    assert eval_envs(Trial(Policy(demos, "EC2C", backbone="flow", kept=True), episodes=20)) == 1
    staged = Trial(Policy(demos, "EC2C", backbone="flow"), episodes=20, start_stage="grasp")
    assert eval_envs(staged) == 1
    seen = []

    def fake_evaluate(run, *, out, num_envs, **kwargs):
        seen.append(num_envs)
        out.mkdir(parents=True, exist_ok=True)
        (out / "eval.json").write_text("{}")

    cache = Cache(tmp_path, progress=False)
    monkeypatch.setattr(cache, "policy", lambda policy: tmp_path / "run")
    monkeypatch.setattr(evaluate_module, "evaluate", fake_evaluate)
    assert cache.trial(flow) == {} and seen == [8]


def test_conditional_counts_read_among_the_earlier_stage():
    from ec2c_gym.studies.reproduce import _numbers, cell_text

    stages = [(True, True, False), (True, False, False), (False, False, False), (True, True, True)]
    reports = [
        {"success": s[2], "stages": dict(zip(("grasped", "placed", "sorted"), s, strict=True))}
        for s in stages
    ]
    policy = Policy(Demos(CONVEYOR_SORT, 3), "EC2C")
    trial = Trial(policy)
    numbers = _numbers(Cell(trial, "placed", given="grasped"), [{"reports": reports}])
    assert numbers == {"counts": [2], "episodes": [3]} and cell_text(numbers).startswith("2/3 [")
    numbers = _numbers(Cell(trial, "grasped"), [{"reports": reports}] * 2)
    assert numbers["counts"] == [3, 3] and cell_text(numbers) == "6/8 [0.41, 0.93]"
    assert cell_text({"counts": [0], "episodes": [0]}) == "0/0"
    assert cell_text({"values": [1.0, float("nan"), 3.0]}) == "2.0 ± 1.4"
    assert cell_text({"values": [float("nan")]}) == "-"


def test_evaluation_refuses_to_override_the_checkpoints_observation(quick_all):
    from ec2c_gym.policies.evaluate import EvalError, evaluate

    _, _, out, _ = quick_all
    run = next(p for p in (out / "runs").iterdir() if (p / "done.json").is_file())
    with pytest.raises(EvalError, match="observation keywords"):
        evaluate(run, episodes=1, env_kwargs={"obs_mode": "E"}, progress=False)
    with pytest.raises(EvalError, match="cannot make"):
        evaluate(run, episodes=1, env_kwargs={"no_such_keyword": 1}, progress=False)


def test_merged_recordings_hold_both_in_order(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from ec2c_gym.datasets.merge import merge_recordings
    from ec2c_gym.datasets.record import RecordError, load_episode_metadata, record

    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    record(PLUG_CLEAR, 1, a, seed=0, progress=False)
    record(PLUG_CLEAR, 1, b, seed=50, env_kwargs={"payload_mass": 0.5}, progress=False)
    assert merge_recordings([a, b], c) == 2
    meta = load_episode_metadata(c)
    assert [m["episode_index"] for m in meta] == [0, 1]
    assert [m["seed"] for m in meta] == [m["seed"] for m in load_episode_metadata(a)] + [
        m["seed"] for m in load_episode_metadata(b)
    ]
    merged = LeRobotDataset("ec2c/merged", root=c, video_backend="pyav")
    parts = [LeRobotDataset(f"ec2c/{p.name}", root=p, video_backend="pyav") for p in (a, b)]
    assert len(merged) == sum(len(p) for p in parts)
    offset = 0
    for part in parts:
        for i in (0, len(part) - 1):
            got, want = merged[offset + i], part[i]
            assert np.array_equal(got["observation.state"], want["observation.state"])
            assert np.array_equal(got["action"], want["action"])
        offset += len(part)
    with pytest.raises(RecordError, match="exists"):
        merge_recordings([a, b], c)
    with pytest.raises(RecordError, match="share episode seeds"):
        merge_recordings([a, a], tmp_path / "d")
    with pytest.raises(RecordError, match="at least two"):
        merge_recordings([a], tmp_path / "e")


def test_the_results_page_rewrites_its_marked_blocks_from_the_records(quick_sweeps, tmp_path):
    from ec2c_gym.studies import STUDIES

    page = tmp_path / "docs" / "results.md"
    page.parent.mkdir()
    blocks = "".join(
        f"Before {n}.\n<!-- table: {n} -->\nstale\n<!-- end table -->\n" for n in STUDIES
    )
    page.write_text("# Results\n\nThe discussion, kept.\n\n" + blocks + "After.\n")
    script = [sys.executable, "tools/results_page.py", "--from", str(quick_sweeps)]
    texts = []
    for _ in range(2):  # a second run writes the same page: blocks are replaced, not appended
        proc = subprocess.run(
            [*script, "--page", str(page)], capture_output=True, text=True, cwd=_ROOT
        )
        assert proc.returncode == 0, proc.stderr[-2000:]
        texts.append(page.read_text())
    text = texts[1]
    assert texts[0] == text and "stale" not in text
    assert text.startswith("# Results\n\nThe discussion, kept.\n") and text.endswith("After.\n")
    for name in STUDIES:
        record = _load(quick_sweeps, name)
        block = text.split(f"<!-- table: {name} -->")[1].split("<!-- end table -->")[0]
        assert f"### {name}: " in block and f"reproduce {name} --policy mlp" in block
        for cell in record["cells"]:  # every cell of the record, as the table shows it
            assert cell["text"] in block
        assert (tmp_path / "docs" / "results" / "reproduce" / f"{name}.png").is_file()
        assert text.index(f"Before {name}.") < text.index(f"<!-- table: {name} -->")
    page.write_text("<!-- table: no_such_table -->\n<!-- end table -->\n")
    proc = subprocess.run([*script, "--page", str(page)], capture_output=True, text=True, cwd=_ROOT)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert "no_such_table" in proc.stderr


def test_the_papers_backbone_runs_a_table_through_the_same_path(tmp_path):
    proc = run_cli("reproduce", "latency_results", "--quick", "--policy", "diffusion", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    record = _load(tmp_path / "reproduce_out", "latency_results")
    assert record["backbone"] == "diffusion" and record["work_done"]["train"] == 1
    (run,) = (tmp_path / "reproduce_out" / "runs").iterdir()
    assert "-diffusion-EC2C-inpaint-T9-" in run.name
    spec = json.loads((run / "pretrained_model" / "ec2c_policy.json").read_text())
    assert spec["backbone"] == "diffusion" and spec["inpaint_k_max"] > 0


def test_the_task_demos_sweep_nests_disjoint_recordings():
    from ec2c_gym.studies.sweeps import DEMO_COUNTS, _demos_up_to

    full = Budget()
    for count in DEMO_COUNTS:
        demos = _demos_up_to(full, TOSS, count)
        assert demos.total == count
        parts = demos.parts or (demos,)
        assert len({p.seed for p in parts}) == len(parts)
        starts = sorted(p.seed for p in parts)
        gaps = zip(starts[:-1], starts[1:], parts[:-1], strict=True)
        assert all(b - a > 2 * p.episodes for a, b, p in gaps)
    small = _demos_up_to(full, TOSS, 100).parts
    assert small == _demos_up_to(full, TOSS, 800).parts[:2]
    assert _demos_up_to(Budget(quick=True), TOSS, 4).total == 4


def test_a_sweeps_default_column_is_the_tables_cell():
    """A keyword at the env's default (the env's own or its task's) leaves the demonstrations,
    and so their cache entry, unchanged; any other value is kept."""
    from ec2c_gym.envs.registry import entry
    from ec2c_gym.studies.sweeps import sweep_contact_variation

    full = Budget()
    assert entry(WIPE).keyword_defaults()["erase_force"] == 10.0
    assert full.demos(WIPE, erase_force=10.0, contact_variation=1.0) == full.demos(WIPE)
    assert dict(full.demos(WIPE, erase_force=8.0).env_kwargs) == {"erase_force": 8.0}
    table = sweep_contact_variation(full)
    wipe = table.rows[0].cells[table.columns.index("variation 1")].trial.policy.demos
    assert wipe == full.demos(WIPE) and wipe.env_kwargs == ()


def test_the_chamfer_sweeps_default_column_is_the_main_tables_plug_cell():
    from ec2c_gym.studies.sweeps import CHAMFERS, sweep_prong_chamfer
    from ec2c_gym.studies.tables import main_results

    full = Budget()
    table = sweep_prong_chamfer(full)
    main = main_results(full)
    clear = main.columns.index("Plug (Clear)")
    e2c = next(r for r in main.rows if r.label == "E2C").cells[clear].trial
    assert table.rows[0].label == "PlugClear E2C"
    assert table.rows[0].cells[CHAMFERS.index(0.001)].trial == e2c
    seen = [dict(c.trial.policy.demos.env_kwargs).get("prong_chamfer") for c in table.rows[0].cells]
    assert seen == [0.0, 0.0005, None, 0.0015]


def test_the_work_time_survives_reruns_and_ignores_what_it_cannot_read(tmp_path):
    """``work_seconds``: summed over the runs that worked, kept by a cached rerun, reset by a
    record of other settings, and 0 for a file that is not a record."""
    from ec2c_gym.studies.reproduce import _previous, _work_seconds

    settings = {"seeds": 3, "backbone": "mlp", "obs": "state", "quick": False}
    path = tmp_path / "t.json"

    def work(seconds: float, worked: bool, at: dict = settings) -> float:
        return _work_seconds(_previous(path, at), seconds, worked)

    assert work(5.0, True) == 5.0
    path.write_text(json.dumps({**settings, "seconds": 60.0, "work_done": {"train": 2}}))
    assert work(1.0, False) == 60.0
    assert work(10.0, True) == 70.0
    path.write_text(json.dumps({**settings, "seconds": 1.0, "work_seconds": 70.0}))
    assert work(1.0, False) == 70.0
    assert work(1.0, False, {**settings, "seeds": 1}) == 0.0
    for broken in ('{"seeds": 3', "[1, 2]", '{"seeds": 3, "work_done": {"x": 1}}'):
        path.write_text(broken)
        assert work(2.0, True, {"seeds": 3}) == 2.0


def test_a_cached_rerun_keeps_the_date_its_cells_were_measured(tmp_path):
    from ec2c_gym.studies.reproduce import _measured, _previous

    table = TABLES["horizon_ablation"](Budget(quick=True))
    settings = {"seeds": 1, "backbone": "mlp", "obs": "state", "quick": True}
    path = tmp_path / "t.json"
    earlier = {"ids": [PLUG_CLEAR], "version": "0.0.9", "date": "2026-01-02"}
    path.write_text(json.dumps({**settings, "measured": earlier}))
    assert _measured(_previous(path, settings), table, worked=False) == earlier
    today = _measured(_previous(path, settings), table, worked=True)
    assert today["date"] == dt.date.today().isoformat() and today != earlier
    assert set(today["ids"]) == {t.policy.demos.env_id for t in table.trials()}
    path.write_text(json.dumps({**settings, "measured": {"date": "2026-01-02"}}))  # malformed
    assert _measured(_previous(path, settings), table, worked=False) == today
