"""Each study's expected outcomes are data: one dated file a study that parses, names the ids its
table runs and is what a generated table prints; no long literal in the package narrates them."""

from __future__ import annotations

import ast
import datetime as dt
from pathlib import Path

import pytest

from ec2c_gym.envs.registry import PLUG_CLEAR, REGISTRY, WIPE
from ec2c_gym.studies import ceilings, expectations
from ec2c_gym.studies.expectations import ExpectationError, expected_line, latest
from ec2c_gym.studies.reproduce import STUDIES, _markdown
from ec2c_gym.studies.tables import RECIPE, TABLES, Budget, Table

PACKAGE = Path(__file__).parents[1] / "ec2c_gym"
#: A table's variants that keep their own file: Table 5 from cameras, the dynamic tasks with
#: the flow backbone, every table with each task's recipe (key: the table and the budget that
#: builds it).
VARIANTS = {
    "payload_generalization_images": ("payload_generalization", Budget(quick=True, obs="images")),
    "dynamic_tasks_flow": ("dynamic_tasks", Budget(quick=True, backbone="flow")),
    **{f"{name}_{RECIPE}": (name, Budget(quick=True, backbone=RECIPE)) for name in TABLES},
}
KEYS = (*STUDIES, "ceilings", *VARIANTS)
#: The paper's tables and the ceilings are run again on every id bump: their newest entry
#: predicts the registered ids. A sweep's newest entry may predict older ids of its tasks.
CURRENT = (*TABLES, *VARIANTS, "ceilings")
#: The longest string a module may hold outside a docstring.
LONGEST = 1200


def _budget(key: str) -> Budget:
    return VARIANTS[key][1] if key in VARIANTS else Budget(quick=True)


def _table(key: str) -> Table:
    name = VARIANTS[key][0] if key in VARIANTS else key
    return STUDIES[name](_budget(key))


def _env_ids(key: str) -> set[str]:
    """The registered ids the study runs."""
    if key == "ceilings":
        return set(REGISTRY)
    return {trial.policy.demos.env_id for trial in _table(key).trials()}


def _task(env_id: str) -> tuple[str, int]:
    name, _, version = env_id.rpartition("-v")
    return name, int(version)


def test_every_file_is_a_study_and_every_study_has_one():
    files = {p.stem for p in expectations.EXPECTED_DIR.glob("*.md")}
    assert files == set(KEYS)


@pytest.mark.parametrize("key", KEYS)
def test_every_entry_predicts_the_studys_tasks_at_ids_no_newer_than_the_registrys(key):
    entries = expectations.expectations(key)
    assert entries and entries[-1] == latest(key)
    runs = {_task(i)[0]: _task(i)[1] for i in _env_ids(key)}
    for entry in entries:
        assert len(set(entry.ids)) == len(entry.ids), entry.heading()
        assert {_task(i)[0] for i in entry.ids} == set(runs), entry.heading()
        assert all(_task(i)[1] <= runs[_task(i)[0]] for i in entry.ids), entry.heading()
        assert entry.date <= dt.date.today(), entry.heading()


@pytest.mark.parametrize("key", CURRENT)
def test_the_tables_and_ceilings_newest_entry_predicts_the_registered_ids(key):
    assert set(latest(key).ids) == _env_ids(key)
    assert set(latest(key).ids) <= set(REGISTRY)


@pytest.mark.parametrize("key", [*STUDIES, *VARIANTS])
def test_a_generated_table_prints_its_newest_entry(key):
    table = _table(key)
    texts = [["1/2 [0.09, 0.91]"] * len(row.cells) for row in table.rows]
    md = _markdown(table, texts, 1, _budget(key), 1.0)
    entry = latest(key)
    assert expected_line(key) in md and entry.text in md
    others = [e.text for e in expectations.expectations(key)[:-1]]
    assert not any(text in md for text in others if text not in entry.text)


def test_the_ceilings_table_prints_its_newest_entry():
    cells = [
        {"row": env_id, "column": c.label, "text": "1/2"}
        for env_id in REGISTRY
        for c in ceilings.CEILINGS
    ]
    md = ceilings.markdown(cells, 2, 1.0)
    assert latest("ceilings").text in md and expected_line("ceilings") in md


GOOD = f"""# s

What the study is.

## 2026-12-20 · {WIPE}, {PLUG_CLEAR}

The first
entry's text.

## 2026-12-24 · {WIPE}

The second.
"""


def test_a_file_parses_into_dated_entries_oldest_first(tmp_path, monkeypatch):
    monkeypatch.setattr(expectations, "EXPECTED_DIR", tmp_path)
    (tmp_path / "s.md").write_text(GOOD)
    first, second = expectations.expectations("s")
    assert first.date == dt.date(2026, 12, 20)
    assert first.ids == (WIPE, PLUG_CLEAR)
    assert first.text == "The first entry's text."
    assert latest("s") == second and second.text == "The second."
    line = expected_line("s")
    assert f"(2026-12-24, {WIPE}): The second." in line and "expected/s.md" in line


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        (GOOD.replace("# s\n", "# other\n"), "title"),
        (GOOD.replace("# s\n", ""), "title"),
        ("", "title"),
        ("# s\n\nOnly prose.\n", "no entry"),
        (GOOD.replace("2026-12-20 · ", ""), "heading must read"),
        (GOOD.replace(f" · {WIPE}\n", "\n"), "heading must read"),
        (GOOD.replace("2026-12-20", "2026-13-40"), "not a date"),
        (GOOD.replace(PLUG_CLEAR, "PlugClear-v8"), "not an env id"),
        (GOOD.replace(PLUG_CLEAR, f"{PLUG_CLEAR},"), "not an env id"),
        (GOOD.replace("The second.\n", "\n"), "no text"),
        (GOOD.replace("2026-12-24", "2026-12-19"), "oldest first"),
    ],
)
def test_a_malformed_file_raises_naming_the_problem(tmp_path, monkeypatch, text, problem):
    monkeypatch.setattr(expectations, "EXPECTED_DIR", tmp_path)
    (tmp_path / "s.md").write_text(text)
    with pytest.raises(ExpectationError, match=problem):
        expectations.expectations("s")


def test_a_study_without_a_file_raises(tmp_path, monkeypatch):
    monkeypatch.setattr(expectations, "EXPECTED_DIR", tmp_path)
    with pytest.raises(ExpectationError, match="no expectations file"):
        latest("main_results")
    assert issubclass(ExpectationError, ValueError)


def _docstrings(tree: ast.Module) -> set[int]:
    kinds = (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)
    return {
        id(node.body[0].value)
        for node in ast.walk(tree)
        if isinstance(node, kinds)
        and node.body
        and isinstance(node.body[0], ast.Expr)
        and isinstance(node.body[0].value, ast.Constant)
    }


def _literal_length(node: ast.AST) -> int:
    """A string literal's length (implicitly joined constants are one ``Constant``); an
    f-string's, its constant parts together."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return len(node.value)
    if isinstance(node, ast.JoinedStr):
        return sum(_literal_length(v) for v in node.values)
    return 0


def test_no_string_literal_in_the_package_outside_a_docstring_is_long():
    long = []
    for file in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(file.read_text(), str(file))
        docstrings = _docstrings(tree)
        for node in ast.walk(tree):
            if id(node) not in docstrings and _literal_length(node) > LONGEST:
                long.append(f"{file.relative_to(PACKAGE)}:{node.lineno} ({_literal_length(node)})")
    assert not long, f"literals over {LONGEST} characters (data belongs in files): {long}"
