"""Train residual (or from-scratch torque) PPO/SAC: a thin script over :mod:`bipedenv.training`.

    python baselines/train_residual.py --algo ppo --mode residual --timesteps 50000 \
        --env-id BTSLIPWalkerRough-v0 --seed 0 --out runs/ppo_residual_s0

Same flags as ``bipedenv train`` (``--help``). Importable: ``train`` is
:func:`bipedenv.training.train`.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from bipedenv.cli import main as cli_main
from bipedenv.training import train

__all__ = ["main", "train"]


def main(argv: Sequence[str] | None = None) -> int:
    return cli_main(["train", *(sys.argv[1:] if argv is None else argv)])


# The guard matters: SubprocVecEnv's workers re-import this file.
if __name__ == "__main__":
    sys.exit(main())
