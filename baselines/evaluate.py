"""Evaluate the reference controller or a trained model: a thin script over
:mod:`bipedenv.evaluation` (the loop ``bipedenv eval`` and ``bipedenv bench`` use).

    python baselines/evaluate.py --policy reference --env-id BTSLIPWalkerRough-v0 --episodes 20
    python baselines/evaluate.py --policy runs/ppo_residual_s0/model.zip --episodes 20 --json

Same flags as ``bipedenv eval`` (``--help``). Importable: ``evaluate`` is
:func:`bipedenv.evaluation.evaluate`.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from bipedenv.cli import main as cli_main
from bipedenv.evaluation import evaluate

__all__ = ["evaluate", "main"]


def main(argv: Sequence[str] | None = None) -> int:
    return cli_main(["eval", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
