"""docs/results.md shows exactly what its records hold, and names no stale id."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from ec2c_gym.envs.registry import REGISTRY
from ec2c_gym.studies.reproduce import render

ROOT = Path(__file__).parents[1]
PAGE = ROOT / "docs" / "results.md"
ASSETS = ROOT / "docs" / "results" / "reproduce"
BLOCK = re.compile(r"<!-- table: ([\w.-]+) -->\n(.*?)<!-- end table -->", re.DOTALL)
BLOCKS = dict(BLOCK.findall(PAGE.read_text()))


def test_the_page_opens_with_the_claims_and_is_short():
    text = PAGE.read_text()
    assert len(text.splitlines()) <= 600
    headings = [line for line in text.splitlines() if line.startswith("## ")]
    assert headings[0] == "## The paper's claims, ours beside the paper's"
    assert headings[-1].startswith("## Times")
    claims = text.split(headings[0])[1].split("\n## ")[0]
    rows = [line for line in claims.splitlines() if line.startswith("| **")]
    assert len(rows) >= 7 and all("*agrees*" in r or "*differs*" in r for r in rows)


@pytest.mark.parametrize("name", sorted(set(BLOCKS) - {"ceilings"}))
def test_each_table_on_the_page_is_its_record_rendered(name, tmp_path):
    """A record renders to the page's block, cell for cell, without running anything."""
    record = json.loads((ASSETS / f"{name}.json").read_text())
    assert "ceilings" in record and "measured" in record, "the record renders without a run"
    for source in (ASSETS / f"{name}.json", ASSETS / "ceilings.json"):
        shutil.copyfile(source, tmp_path / source.name)
    result = render(tmp_path / f"{name}.json")
    assert result.markdown.strip()[1:] in BLOCKS[name]  # the page demotes the heading
    for cell in record["cells"]:
        assert cell["text"] in BLOCKS[name]
    assert set(record["measured"]["ids"]) <= set(REGISTRY)


def test_the_ceilings_block_is_the_ceilings_record():
    record = json.loads((ASSETS / "ceilings.json").read_text())
    assert {c["row"] for c in record["cells"]} == set(REGISTRY)
    for cell in record["cells"]:
        assert cell["text"] in BLOCKS["ceilings"]
