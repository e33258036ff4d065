"""The recipes ``ec2c-gym train`` fills its unset flags from: one a registered id, each a
valid training setting, the docs' table as the table in the code; the CLI trains a task's
recipe, a flag wins over it, and an inpainting policy is evaluated in its own mode."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from ec2c_gym.cli import main
from ec2c_gym.envs.memory import MEMORY_OF
from ec2c_gym.envs.registry import PLUG_BLIND, PLUG_CLEAR, REGISTRY, TOSS
from ec2c_gym.policies.backbones import BACKBONES
from ec2c_gym.policies.recipes import PLAIN, RECIPES, Recipe, recipe

ROOT = Path(__file__).parents[1]


def test_every_registered_id_has_a_valid_recipe_with_its_measurement():
    assert set(RECIPES) == set(REGISTRY)
    for r in RECIPES.values():
        assert r.policy in BACKBONES and r.memory_of in MEMORY_OF
        assert r.obs_history >= 1 and r.memory >= 0 and r.measured


def test_camera_policies_and_unknown_ids_take_the_plain_defaults():
    assert recipe(PLUG_CLEAR, "images") is PLAIN
    assert recipe("EC2C-Nothing-v1") is PLAIN
    assert recipe(PLUG_CLEAR) is RECIPES[PLUG_CLEAR] and RECIPES[PLUG_CLEAR].policy == "flow"


def test_the_flags_name_what_differs_from_the_plain_defaults():
    assert PLAIN.flags() == ""
    r = Recipe("flow", obs_history=9, inpaint=True, memory=4, memory_of="task", kept=True)
    assert r.flags() == (
        "--policy flow --obs-history 9 --inpaint --memory 4 --memory-of task --kept"
    )
    assert r.describe() == "flow, T_obs 9, committed prefix, memory 4 (task), kept estimate"


def test_the_docs_table_is_the_code_s():
    """docs/policies.md's recipe table: one row a task, its flags exactly the recipe's."""
    text = (ROOT / "docs" / "policies.md").read_text()
    section = text.split("## The recipe a task measured best with")[1].split("\n## ")[0]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == 4 and cells[0] in {e.id.split("-")[1] for e in REGISTRY.values()}:
            flags = re.findall(r"`([^`]*)`", cells[1])
            rows[cells[0]] = flags[0] if flags else ""
    assert rows == {env_id.split("-")[1]: r.flags() for env_id, r in RECIPES.items()}


def _bare_recording(root: Path, env_id: str) -> Path:
    """A folder ``recording()`` reads as one episode of ``env_id`` (its metadata alone)."""
    (root / "meta").mkdir(parents=True)
    (root / "meta" / "info.json").write_text("{}")
    (root / "meta" / "ec2c_episodes.jsonl").write_text(json.dumps({"env_id": env_id, "seed": 0}))
    return root


@pytest.mark.parametrize(("env_id", "note"), [(PLUG_BLIND, True), (PLUG_CLEAR, False)])
def test_train_names_the_recorder_a_recipe_was_measured_with(tmp_path, capsys, env_id, note):
    """PlugBlind's recipe was measured on the expert's demonstrations, and ``train`` says so
    beside the recipe it fills in; PlugClear's was measured on the plain recorder's."""
    import argparse

    from ec2c_gym.cli import _with_recipe

    unset = dict.fromkeys(("policy", "obs_history", "inpaint", "memory", "memory_of", "kept"))
    dataset = str(_bare_recording(tmp_path / "d", env_id))
    args = argparse.Namespace(dataset=dataset, obs="state", **unset)
    _with_recipe(args)
    out = capsys.readouterr().out
    assert f"{env_id}'s recipe" in out
    assert ("`ec2c-gym record --expert`" in out) is note
    assert (args.policy, args.memory) == (RECIPES[env_id].policy, RECIPES[env_id].memory)


@pytest.mark.lerobot
@pytest.mark.slow
def test_train_fills_its_unset_flags_from_the_task_s_recipe(tmp_path, capsys):
    """On a Toss recording the CLI trains the flow with T_obs 9 and the committed prefix (and
    says so); ``--policy mlp`` wins over the recipe's backbone and keeps the rest; the
    inpainting policy is evaluated in inpaint mode unless told."""
    from ec2c_gym.datasets.record import record
    from ec2c_gym.policies.evaluate import evaluate
    from ec2c_gym.policies.spec import run_spec

    record(TOSS, 2, tmp_path / "data", progress=False)
    base = ["train", "--dataset", str(tmp_path / "data"), "--io", "EC2C", "--steps", "2"]
    assert main([*base, "--eval-every", "2", "--out", str(tmp_path / "recipe")]) == 0
    assert f"{TOSS}'s recipe" in capsys.readouterr().out
    spec = run_spec(tmp_path / "recipe")
    assert (spec.backbone, spec.obs_history, spec.inpaint_k_max > 0) == ("flow", 9, True)
    flags = ["--policy", "mlp", "--eval-every", "2", "--out", str(tmp_path / "mlp")]
    assert main([*base, *flags]) == 0
    spec = run_spec(tmp_path / "mlp")
    assert (spec.backbone, spec.obs_history, spec.inpaint_k_max > 0) == ("mlp", 9, True)
    settings = json.loads((tmp_path / "mlp" / "train_settings.json").read_text())
    assert settings["memory"] == 0
    summary = evaluate(tmp_path / "mlp", episodes=1, progress=False, device="cpu")
    assert summary.mode == "inpaint"
    assert evaluate(tmp_path / "mlp", episodes=1, mode="sync", progress=False).mode == "sync"
