"""``ec2c-gym reproduce --policy recipe``: every cell trains its task's recipe, at its row's
T_obs, read against the table's own expected outcome for the recipes."""

from __future__ import annotations

import json

import pytest
from cli_run import run_cli

from ec2c_gym.envs.registry import CONVEYOR_SORT, PLUG_BLIND, WIPE
from ec2c_gym.studies import TABLES, Budget
from ec2c_gym.studies.tables import RECIPE

pytestmark = [pytest.mark.lerobot, pytest.mark.xdist_group("reproduce_recipe")]


@pytest.mark.parametrize("name", list(TABLES))
def test_each_cell_trains_its_tasks_recipe_at_its_rows_horizon(name):
    from ec2c_gym.policies.recipes import RECIPES

    plain = TABLES[name](Budget(quick=True))
    table = TABLES[name](Budget(quick=True, backbone=RECIPE))
    assert len(table.trials()) == len(plain.trials())
    for trial, mlp in zip(table.trials(), plain.trials(), strict=True):
        policy, chosen = trial.policy, RECIPES[trial.policy.demos.env_id]
        assert policy.backbone == chosen.policy
        assert (policy.memory, policy.kept) == (chosen.memory, chosen.kept)
        if chosen.memory:
            assert policy.memory_of == chosen.memory_of
        assert policy.demos.expert == chosen.expert_demos
        # What the table compares stays the row's.
        assert (policy.obs_history, policy.inpaint, policy.io) == (
            mlp.policy.obs_history,
            mlp.policy.inpaint,
            mlp.policy.io,
        )
        assert (trial.mode, trial.latency, trial.episodes) == (mlp.mode, mlp.latency, mlp.episodes)


def test_a_task_whose_recipe_is_the_mlp_shares_the_mlp_tables_work(tmp_path):
    plain = TABLES["main_results"](Budget(quick=True)).trials()
    table = TABLES["main_results"](Budget(quick=True, backbone=RECIPE)).trials()
    shared = [(r, m) for r, m in zip(table, plain, strict=True) if r.policy.demos.env_id == WIPE]
    assert shared
    assert all(r.folder(tmp_path) == m.folder(tmp_path) for r, m in shared)
    others = [(r, m) for r, m in zip(table, plain, strict=True) if r not in {s for s, _ in shared}]
    assert all(r.policy.folder(tmp_path) != m.policy.folder(tmp_path) for r, m in others)


def test_camera_policies_have_no_recipe_and_train_the_plain_defaults(tmp_path):
    images = TABLES["main_results"](Budget(quick=True, obs="images")).trials()
    table = TABLES["main_results"](Budget(quick=True, obs="images", backbone=RECIPE)).trials()
    assert [t.folder(tmp_path) for t in table] == [t.folder(tmp_path) for t in images]


def test_a_recipe_run_without_its_expected_outcome_is_refused_with_nothing_written(
    tmp_path, monkeypatch
):
    from ec2c_gym.studies import expectations
    from ec2c_gym.studies.reproduce import ReproduceError, reproduce

    kept = tmp_path / "expected"
    kept.mkdir()
    for file in expectations.EXPECTED_DIR.glob("*.md"):
        if file.stem != f"latency_results_{RECIPE}":
            (kept / file.name).write_text(file.read_text())
    monkeypatch.setattr(expectations, "EXPECTED_DIR", kept)
    out = tmp_path / "out"
    with pytest.raises(ReproduceError, match="no expected outcome"):
        reproduce("latency_results", out, quick=True, backbone=RECIPE, progress=False)
    assert not out.exists()


@pytest.mark.slow
def test_the_recipes_run_a_table_through_the_same_path(tmp_path):
    from ec2c_gym.studies.expectations import latest

    proc = run_cli("reproduce", "horizon_ablation", "--quick", "--policy", RECIPE, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = tmp_path / "reproduce_out"
    record = json.loads((out / "horizon_ablation.json").read_text())
    assert record["backbone"] == RECIPE
    markdown = (out / "horizon_ablation.md").read_text()
    assert "each task's recipe" in markdown
    assert latest(f"horizon_ablation_{RECIPE}").text in markdown
    assert "PlugBlind flow, memory 8 (task), the expert's demonstrations" in markdown
    runs = {run.name.split("-s0-")[0] for run in (out / "runs").iterdir()}
    assert runs == {
        "PlugClear-flow-EC2C-T1",
        "PlugClear-flow-EC2C-T9",
        "PlugBlind-flow-EC2C-M8x15task-T1",
        "PlugBlind-flow-EC2C-M8x15task-T9",
        "ConveyorSort-mlp-EC2C-inpaint-T1",
        "ConveyorSort-mlp-EC2C-inpaint-T9",
    }, runs
    (blind,) = (out / "data").glob("PlugBlind-*")
    assert json.loads((blind / "settings.json").read_text())["expert"] is True
    (sort,) = (out / "data").glob("ConveyorSort-*")
    assert json.loads((sort / "settings.json").read_text())["expert"] is False
    assert {CONVEYOR_SORT, PLUG_BLIND} <= set(record["measured"]["ids"])
