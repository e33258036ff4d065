"""Each study's expected outcomes: one file a study, one dated entry a run, written first.

Writing down what a study should find before it runs is the project's method. The entries live
as data beside the code, in ``expected/<study>.md`` (``ceilings`` too), so that git shows each
was committed before the cells it predicts. A file is a title line (``# <study>``), optional
prose, then entries, oldest first::

    ## 2026-12-20 · EC2C-PlugClear-v8, EC2C-PlugBlind-v8

    What the run on those ids should find, and why.

The heading gives the date the entry was written and the env ids it predicts. A table shows
its newest entry (:func:`latest`). A missing file, a first line other than the title, an entry
without a date, ids or text, or dates out of order raise :class:`ExpectationError`.
"""

from __future__ import annotations

import datetime as dt
import re
from dataclasses import dataclass
from pathlib import Path

#: Where the files live (package data).
EXPECTED_DIR = Path(__file__).parent / "expected"
_HEADING = re.compile(r"^## (\d{4}-\d{2}-\d{2}) · (.+)$")
_ID = re.compile(r"^EC2C-[A-Za-z]+-v\d+$")


class ExpectationError(ValueError):
    """A study's expectations file is missing or malformed."""


@dataclass(frozen=True)
class Expectation:
    """One entry: the date it was written, the ids it predicts, what it expects."""

    date: dt.date
    ids: tuple[str, ...]
    text: str

    def heading(self) -> str:
        return f"{self.date.isoformat()}, {', '.join(self.ids)}"


def path(study: str) -> Path:
    """The file of ``study`` (it may not exist)."""
    return EXPECTED_DIR / f"{study}.md"


def _entry(file: Path, heading: str, body: list[str]) -> Expectation:
    match = _HEADING.match(heading)
    if match is None:
        raise ExpectationError(f"{file.name}: an entry heading must read '## YYYY-MM-DD · ids'")
    try:
        date = dt.date.fromisoformat(match[1])
    except ValueError:
        raise ExpectationError(f"{file.name}: {match[1]!r} is not a date") from None
    ids = tuple(i.strip() for i in match[2].split(","))
    bad = [i for i in ids if not _ID.match(i)]
    if bad:
        raise ExpectationError(f"{file.name}: {', '.join(map(repr, bad))} is not an env id")
    text = " ".join(" ".join(line.split()) for line in body if line.strip())
    if not text:
        raise ExpectationError(f"{file.name}: the entry of {match[1]} has no text")
    return Expectation(date, ids, text)


def expectations(study: str) -> tuple[Expectation, ...]:
    """Every entry of ``study``, oldest first."""
    file = path(study)
    if not file.is_file():
        raise ExpectationError(f"{study!r} has no expectations file ({file})")
    lines = file.read_text().splitlines()
    if not lines or lines[0].strip() != f"# {study}":
        raise ExpectationError(f"{file.name}: the first line must be the title '# {study}'")
    entries: list[Expectation] = []
    heading: str | None = None
    body: list[str] = []
    for line in lines[1:]:
        if line.startswith("## "):
            if heading is not None:
                entries.append(_entry(file, heading, body))
            heading, body = line, []
        elif heading is not None:
            body.append(line)
    if heading is not None:
        entries.append(_entry(file, heading, body))
    if not entries:
        raise ExpectationError(f"{file.name}: no entry")
    dates = [e.date for e in entries]
    if dates != sorted(dates):
        raise ExpectationError(f"{file.name}: entries must be oldest first")
    return tuple(entries)


def latest(study: str) -> Expectation:
    """The newest entry of ``study``: what its current run was expected to find."""
    return expectations(study)[-1]


def expected_line(study: str) -> str:
    """The line a generated table carries: the newest entry, and where the others are."""
    entry = latest(study)
    return (
        f"Expected before the run ({entry.heading()}): {entry.text} Every entry: "
        f"`ec2c_gym/studies/expected/{study}.md`."
    )


__all__ = [
    "EXPECTED_DIR",
    "Expectation",
    "ExpectationError",
    "expectations",
    "expected_line",
    "latest",
    "path",
]
