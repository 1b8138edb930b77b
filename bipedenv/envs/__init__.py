"""Gymnasium environments (registered by ``import bipedenv``; ids in docs/envs.md)."""

from bipedenv.envs.base import BipedEnv
from bipedenv.envs.btslip_walker import BTSLIPWalkerEnv
from bipedenv.envs.pushes import Push

__all__ = ["BTSLIPWalkerEnv", "BipedEnv", "Push"]
