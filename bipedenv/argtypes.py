"""Argument checks for the command line: argparse ``type=`` functions and output-path probes.

Every check raises :class:`argparse.ArgumentTypeError` (inside ``type=``) or ``ValueError``
(the probes) with a one-line message naming what was wrong, so ``bipedenv`` exits with code 2
before any work starts instead of failing late with a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

__all__ = [
    "MAX_SEED",
    "existing_file",
    "finite_float",
    "float_in",
    "int_in",
    "json_kwargs",
    "nonnegative_float",
    "nonnegative_int",
    "one_line",
    "positive_float",
    "positive_int",
    "probe_dir",
    "probe_file",
    "seed_int",
]

# Seeds feed numpy's SeedSequence, which takes any non-negative integer; the bound only keeps
# `seed + episode` far from anything surprising.
MAX_SEED = 2**63 - 1


def one_line(text: str) -> str:
    """``text`` with its line breaks and runs of blanks folded into single spaces."""
    return " ".join(str(text).split())


def _int(text: str) -> int:
    try:
        return int(text, 10)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None


def int_in(lo: int, hi: int | None = None) -> Callable[[str], int]:
    """An integer in ``[lo, hi]`` (no upper bound for None)."""

    def check(text: str) -> int:
        value = _int(text)
        if value < lo or (hi is not None and value > hi):
            bound = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
            raise argparse.ArgumentTypeError(f"must be an integer {bound}, got {text!r}")
        return value

    check.__name__ = f"int_in_{lo}_{hi}"
    return check


positive_int = int_in(1)
nonnegative_int = int_in(0)
seed_int = int_in(0, MAX_SEED)


def _float(text: str) -> float:
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def finite_float(text: str) -> float:
    return _float(text)


def positive_float(text: str) -> float:
    value = _float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}")
    return value


def nonnegative_float(text: str) -> float:
    value = _float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text!r}")
    return value


def float_in(lo: float, hi: float) -> Callable[[str], float]:
    """A finite number in ``[lo, hi]``."""

    def check(text: str) -> float:
        value = _float(text)
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"must be a number in [{lo:g}, {hi:g}], got {text!r}")
        return value

    check.__name__ = f"float_in_{lo:g}_{hi:g}"
    return check


def _touch_probe(folder: Path, option: str) -> None:
    """Create and delete a file in ``folder``: the only test of writability that sees
    read-only mounts, ACLs and full quotas the same way the real write will."""
    probe = folder / f".bipedenv-write-probe-{os.getpid()}"
    try:
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as err:
        raise ValueError(f"{option}: cannot write into {folder}: {err.strerror or err}") from None


def probe_dir(path: Path, option: str) -> Path:
    """``path`` as an output folder: created when missing, and writable."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{option}: {path} exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ValueError(f"{option}: cannot create the folder {path}: "
                         f"{err.strerror or err}") from None
    _touch_probe(path, option)
    return path


def probe_file(path: Path, option: str, suffixes: Sequence[str] | None = None) -> Path:
    """``path`` as an output file: the right suffix, not a folder, its folder created and
    writable, and the file itself writable when it exists already."""
    path = Path(path)
    if suffixes is not None and path.suffix.lower() not in suffixes:
        raise ValueError(f"{option}: {path} must end in one of {', '.join(suffixes)}")
    if path.is_dir():
        raise ValueError(f"{option}: {path} is a folder, not a file")
    probe_dir(path.parent, option)
    if path.exists() and not os.access(path, os.W_OK):
        raise ValueError(f"{option}: {path} exists and is not writable")
    return path


def existing_file(path: Path, option: str) -> Path:
    """``path`` as an input file: it exists, is a file and can be read."""
    path = Path(path)
    if not path.exists():
        raise ValueError(f"{option}: no such file {path}")
    if not path.is_file():
        raise ValueError(f"{option}: {path} is not a file")
    if not os.access(path, os.R_OK):
        raise ValueError(f"{option}: {path} is not readable")
    return path


def json_kwargs(text: str | None) -> dict[str, Any]:
    """``--env-kwargs``: a JSON object of env kwargs (empty or None: none)."""
    if not text:
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f"--env-kwargs must be a JSON object, got {text!r}: {err}") from err
    if not isinstance(value, dict):
        raise ValueError(f"--env-kwargs must be a JSON object, got {text!r}")
    if not isinstance(value.get("terrain_kwargs", {}), dict | None):
        raise ValueError("--env-kwargs: terrain_kwargs must be a JSON object, got "
                         f"{json.dumps(value['terrain_kwargs'])}")
    return value
