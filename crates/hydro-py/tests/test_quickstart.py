"""The README's Python example: one text in three places (README.md,
crates/hydro-py/README.md, examples/python/quickstart.py), and it runs.
scripts/check_install.sh runs the same block in a fresh venv from the wheel
(no Rust) and from the sdist."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO

EXAMPLE = REPO / "examples" / "python" / "quickstart.py"
BLOCK = re.compile(r"^<!-- quickstart:[^\n]*-->\n```python\n(.*?)```\n<!-- /quickstart -->$", re.S | re.M)


def _blocks(readme: Path) -> list[str]:
    return BLOCK.findall(readme.read_text(encoding="utf-8"))


def test_readme_examples_equal_the_quickstart_file() -> None:
    if not EXAMPLE.is_file():
        pytest.skip("not run from a repository checkout")
    text = EXAMPLE.read_text(encoding="utf-8")
    for readme in (REPO / "README.md", REPO / "crates" / "hydro-py" / "README.md"):
        assert _blocks(readme) == [text], f"{readme}: the quickstart block differs from {EXAMPLE}"


def test_quickstart_runs(tmp_path: Path) -> None:
    if not EXAMPLE.is_file():
        pytest.skip("not run from a repository checkout")
    out = subprocess.run(
        [sys.executable, str(EXAMPLE)], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines()[0] == "(10001,) (10001, 2)"
