#!/usr/bin/env python3
"""Writes the recorded-signal block of the type stub from the signal table.

`SimulationResult`'s signal attributes are made at import from hydro-sim's
`record::TABLE` (`hydro.SIGNALS`); the stub `crates/hydro-py/python/hydro/
_hydro.pyi` lists them as properties between `# signals: begin` and
`# signals: end`. This script rewrites that block from the installed
`hydro`, so that a new signal is its one `TABLE` line plus running

    python scripts/sync_stub.py            # rewrite the block
    python scripts/sync_stub.py --check    # exit 1 if the block is stale

(`test.sh` runs the check after building the bindings; `test_results.py` and
stubtest fail on a stale stub too).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import hydro

STUB = Path(__file__).resolve().parent.parent / "crates/hydro-py/python/hydro/_hydro.pyi"
BEGIN = "    # signals: begin\n"
END = "    # signals: end\n"


def block() -> str:
    """The stub's lines for every signal of `hydro.SIGNALS`, in table order."""
    return "".join(
        f"    @property\n    def {name}(self) -> NDArray[np.float64]: ...\n" for name in hydro.SIGNALS
    )


def synced(text: str) -> str:
    """`text` (the stub) with its signal block replaced by `block()`."""
    if text.count(BEGIN) != 1 or text.count(END) != 1:
        raise SystemExit(f"{STUB}: expected one '{BEGIN.strip()}' and one '{END.strip()}' line")
    head, rest = text.split(BEGIN)
    _, tail = rest.split(END)
    return head + BEGIN + block() + END + tail


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only check; exit 1 if the stub is stale")
    args = parser.parse_args()
    text = STUB.read_text()
    new = synced(text)
    if new == text:
        print(f"{STUB.name}: the signal block lists the {len(hydro.SIGNALS)} signals of the table")
        return 0
    if args.check:
        print(
            f"{STUB}: the signal block differs from hydro.SIGNALS; run python scripts/sync_stub.py",
            file=sys.stderr,
        )
        return 1
    STUB.write_text(new)
    print(f"{STUB.name}: signal block rewritten ({len(hydro.SIGNALS)} signals)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
