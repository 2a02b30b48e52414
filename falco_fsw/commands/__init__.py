"""Implementations of the `falco` sub-commands (cli.py only parses arguments)."""
from __future__ import annotations

import sys
from pathlib import Path


def output_dir(path: str | Path, prog: str) -> Path | None:
    """The output directory of a command, created if need be; None (and a message
    naming it and why) when it cannot be."""
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"{prog}: cannot create output directory {out}: {exc.strerror}", file=sys.stderr)
        return None
    return out
