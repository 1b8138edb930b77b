"""bipedenv: MuJoCo Gymnasium environments for planar bipedal walking."""

__version__ = "0.1.0"
