"""Size figures of a checkout: lines per package folder, long files and functions, the README.

    python tools/code_stats.py [ROOT]

Counts every line of the ``.py`` files under ``ROOT/ec2c_gym`` (by first folder; loose modules
as ``(top)``) and of ``ROOT/rust``; lists the files over 400 lines and the functions over 80
lines (from ``def`` to their last line, docstring included).
"""

from __future__ import annotations

import ast
import sys
from collections import Counter
from pathlib import Path

LONG_FILE, LONG_FUNCTION = 400, 80


def main() -> None:
    root = Path(sys.argv[1] if len(sys.argv) > 1 else ".").resolve()
    package = root / "ec2c_gym"
    folders: Counter[str] = Counter()
    long_files, long_functions = [], []
    for path in sorted(package.rglob("*.py")):
        text = path.read_text()
        n = len(text.splitlines())
        rel = path.relative_to(package)
        folders[rel.parts[0] if len(rel.parts) > 1 else "(top)"] += n
        if n > LONG_FILE:
            long_files.append((n, str(rel)))
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = (node.end_lineno or node.lineno) - node.lineno + 1
                if length > LONG_FUNCTION:
                    long_functions.append((length, f"{rel}:{node.name}"))
    rust = sum(len(p.read_text().splitlines()) for p in (root / "rust").rglob("*.rs"))
    loose = sum(1 for p in package.glob("*.py") if p.name != "__init__.py")
    print(f"root {root}")
    print("lines per folder (.py):")
    for name, n in sorted(folders.items()):
        print(f"  {name:12s} {n:6d}")
    print(f"  {'total':12s} {sum(folders.values()):6d}   (rust/: {rust})")
    print(f"loose top-level modules: {loose}")
    print(f"files over {LONG_FILE} lines: {len(long_files)}")
    for n, name in sorted(long_files, reverse=True):
        print(f"  {n:5d} {name}")
    print(f"functions over {LONG_FUNCTION} lines: {len(long_functions)}")
    for n, name in sorted(long_functions, reverse=True):
        print(f"  {n:5d} {name}")
    print(f"README lines: {len((root / 'README.md').read_text().splitlines())}")


if __name__ == "__main__":
    main()
