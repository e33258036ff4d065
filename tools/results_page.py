"""Regenerate the tables of ``docs/results.md`` from their json records.

The page is hand-written around marked blocks::

    <!-- table: main_results -->
    ...generated: the table, its expectation, its figure and the command that runs it...
    <!-- end table -->

Each block is written again from ``docs/results/reproduce/<name>.json``
(:func:`ec2c_gym.studies.reproduce.render`; ``ceilings`` from its own record), so the page
shows exactly the cells its records hold. ``--from DIR`` first copies the named records (and
the ceilings) from a reproduction's ``--out``. Everything outside the blocks is kept. A block
naming no record, or a record of no study, exits 2 with one line.

    python tools/results_page.py [--from reproduce_out] [--page docs/results.md]
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import sys
from pathlib import Path

from ec2c_gym.studies import ceilings
from ec2c_gym.studies.reproduce import ReproduceError, render

BLOCK = re.compile(r"(<!-- table: ([\w.-]+) -->\n)(.*?)(<!-- end table -->)", re.DOTALL)


def _demoted(markdown: str) -> str:
    """A table's markdown with its heading one level down: the page's sections hold them."""
    return "#" + markdown.strip() if markdown.startswith("## ") else markdown.strip()


def section(name: str, assets: Path) -> str:
    """The generated text of block ``name``: its table, how to run it, its figure."""
    path = assets / f"{name}.json"
    if not path.is_file():
        raise ReproduceError(f"no record {path} for the page's table {name!r}")
    record = json.loads(path.read_text())
    if record.get("table") == "ceilings":
        body = ceilings.markdown(
            record["cells"], record["episodes"], record["seconds"], record.get("measured")
        )
        path.with_suffix(".md").write_text(body)
        return _demoted(body) + "\n\nRun: `ec2c-gym reproduce ceilings --out reproduce_out`.\n"
    result = render(path)
    command = f"ec2c-gym reproduce {record['table']} --policy {record['backbone']}"
    command += f" --seeds {record['seeds']}" if record["seeds"] > 1 else ""
    command += " --obs images" if record.get("obs") == "images" else ""
    figure = f"![{name}](results/reproduce/{name}.png)"
    return f"{_demoted(result.markdown)}\n\nRun: `{command} --out reproduce_out`.\n\n{figure}\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--from", dest="source", type=Path, help="a reproduction's --out")
    parser.add_argument("--page", type=Path, default=Path("docs/results.md"))
    args = parser.parse_args()
    page = args.page.read_text()
    assets = args.page.parent / "results" / "reproduce"
    names = [m[2] for m in BLOCK.finditer(page)]
    try:
        if args.source is not None:
            assets.mkdir(parents=True, exist_ok=True)
            for name in dict.fromkeys(["ceilings", *names]):
                if (args.source / f"{name}.json").is_file():
                    shutil.copyfile(args.source / f"{name}.json", assets / f"{name}.json")
        texts = {name: section(name, assets) for name in dict.fromkeys(names)}
    except (ReproduceError, OSError, KeyError, ValueError) as exc:
        print(f"results_page: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    page = BLOCK.sub(lambda m: m[1] + "\n" + texts[m[2]] + "\n" + m[4], page)
    args.page.write_text(page)
    print(f"{args.page}: {len(texts)} tables")


if __name__ == "__main__":
    main()
