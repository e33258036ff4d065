"""The product speaks of itself only: no text or file name says how the project was made.

A measurement is named by what it is (the env ids, the package version, the date), never by
a round of work, an issue, a review or a plan. This walks every text file the repository
ships (README, CHANGELOG, docs/ with docs/results/, the package, benchmarks/, tools/,
scripts/, tests/, the CI script) and every path, and fails on the first such phrase. The
pages that describe the package (README, docs/*.md) name only the env ids it registers.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from ec2c_gym import REGISTRY
from ec2c_gym.envs.registry import WIPE

ROOT = Path(__file__).parents[1]
#: Phrases that say how the project was made, not what it is.
PHRASES = re.compile(
    r"\bsessions? ?\d+|\bsession-\d+|\bsession\d+|\b(this|next|a later|the last) session\b"
    r"|\bissues? #?\d+|\bissue's\b|\b(the|this|that|an?) [\w-]+ issue\b"
    r"|\bthe issue\b|\breview(er)?'?s?\b|\breview (fix|finding)|\b(its|the) first draft\b"
    r"|(?-i:\bTODO\b|\bFIXME\b|\bXXX\b)|\bstill to (do|run|come)\b|\bnot yet\b|\bunder way\b"
    r"|\b(a|the) later run\b|\bthis (round|wave|stop)\b|\bround of work\b|\bat (the|this) "
    r"(stop|writing)\b|\bleft for (a )?later\b",
    re.IGNORECASE,
)
#: A full env id; the pages name only the registered ones.
ENV_ID = re.compile(r"EC2C-([A-Za-z]+)-v(\d+)")
SUFFIXES = {".md", ".py", ".pyi", ".rs", ".toml", ".txt", ".xml", ".json", ".yml", ".cfg", ""}


def _shipped() -> list[Path]:
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard"],
        cwd=ROOT, capture_output=True, text=True, check=True,
    ).stdout.split("\n")  # fmt: skip
    return [ROOT / p for p in listed if p and (ROOT / p).is_file()]


def _hits(path: Path) -> list[str]:
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        return []
    return [
        f"{path.relative_to(ROOT)}:{n}: {m[0]!r}"
        for n, line in enumerate(text.splitlines(), 1)
        for m in PHRASES.finditer(line)
    ]


def test_no_text_says_how_the_project_was_made():
    files = [p for p in _shipped() if p.suffix in SUFFIXES and p != Path(__file__)]
    hits = [hit for path in files for hit in _hits(path)]
    assert not hits, f"{len(hits)} phrases, e.g.:\n" + "\n".join(hits[:40])


def test_no_file_name_says_how_it_was_made():
    names = [str(p.relative_to(ROOT)) for p in _shipped()]
    assert not [n for n in names if PHRASES.search(n.replace("_", " "))]


@pytest.mark.parametrize(
    "text",
    ["as in session 16", "issue 22's target", "a review finding", "still to do",
     "TODO: rerun", "the learned-policy issue's probe", "left for a later run",
     "as the issue asks", "measured with its first draft"],
)  # fmt: skip
def test_the_phrases_are_caught(text):
    assert PHRASES.search(text)


@pytest.mark.parametrize(
    "text",
    ["a teleoperation session", "the reviewed ids", WIPE, "issued commands"],
)
def test_plain_words_pass(text):
    assert not PHRASES.search(text)


#: The pages that describe the current package (README and docs/*.md; the CHANGELOG and the
#: dated records under docs/results/ name the ids they were written for).
PAGES = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md")])


def _stale_ids(text: str) -> list[str]:
    current = {m[1]: m[2] for m in map(ENV_ID.fullmatch, REGISTRY) if m}
    return [
        f"{m[0]} (current: EC2C-{m[1]}-v{current[m[1]]})"
        if m[1] in current
        else f"{m[0]} (no such task)"
        for m in ENV_ID.finditer(text)
        if current.get(m[1]) != m[2]
    ]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_pages_name_only_the_registered_env_ids(page):
    stale = _stale_ids(page.read_text())
    assert not stale, f"{page.relative_to(ROOT)} names {', '.join(stale)}"


def test_a_stale_or_unknown_id_is_caught():
    name = next(iter(REGISTRY))
    task, version = ENV_ID.findall(name)[0]
    assert not _stale_ids(f"`{name}` and {name}.")
    assert _stale_ids(f"EC2C-{task}-v{int(version) - 1}") == [
        f"EC2C-{task}-v{int(version) - 1} (current: {name})"
    ]
    assert _stale_ids(f"EC2C-{task}Extra-v{version}") == [
        f"EC2C-{task}Extra-v{version} (no such task)"
    ]
