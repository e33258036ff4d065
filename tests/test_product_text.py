"""The product speaks of itself only: no text or file name says how the project was made.

A measurement is named by what it is (the env ids, the package version, the date), never by
a round of work, an issue, a review or a plan. This walks every text file the repository
ships (README, CHANGELOG, docs/ with docs/results/, the package, benchmarks/, tools/,
scripts/, tests/, the CI script) and every path, and fails on the first such phrase.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
#: Phrases that say how the project was made, not what it is.
PHRASES = re.compile(
    r"\bsessions? ?\d+|\bsession-\d+|\bsession\d+|\b(this|next|a later|the last) session\b"
    r"|\bissues? #?\d+|\bissue's\b|\b(the|this|that|an?) [\w-]+ issue\b"
    r"|\breview(er)?'?s?\b|\breview (fix|finding)"
    r"|(?-i:\bTODO\b|\bFIXME\b|\bXXX\b)|\bstill to (do|run|come)\b|\bnot yet\b|\bunder way\b"
    r"|\b(a|the) later run\b|\bthis (round|wave|stop)\b|\bround of work\b|\bat (the|this) "
    r"(stop|writing)\b|\bleft for (a )?later\b",
    re.IGNORECASE,
)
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
     "TODO: rerun", "the learned-policy issue's probe", "left for a later run"],
)  # fmt: skip
def test_the_phrases_are_caught(text):
    assert PHRASES.search(text)


@pytest.mark.parametrize(
    "text",
    ["a teleoperation session", "the reviewed ids", "EC2C-Wipe-v7", "issued commands"],
)
def test_plain_words_pass(text):
    assert not PHRASES.search(text)
