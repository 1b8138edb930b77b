"""Rendering: offscreen frames from the tracking camera, the terrain redrawn on reset, videos."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import bipedenv  # noqa: F401  (registers the ids)


def test_rgb_and_depth_frames_from_the_tracking_camera() -> None:
    env = gym.make("BTSLIPWalker-v0", render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 5.0  # a picture, not a blank
    for _ in range(30):
        env.step(np.zeros(6))
    later = env.render()
    # The camera follows the trunk: after 0.3 s of walking the robot is still in the picture,
    # so the frames resemble each other rather than the robot leaving the frame.
    assert np.mean(np.abs(later.astype(int) - frame.astype(int))) < 40
    env.close()
    depth = gym.make("BTSLIPWalker-v0", render_mode="depth_array", width=160, height=120)
    depth.reset(seed=0)
    image = depth.render()
    assert image.shape == (120, 160) and image.dtype == np.float32
    assert 0.0 <= image.min() < image.max() <= 1.0
    depth.close()


def test_a_redrawn_terrain_shows_in_an_open_renderer() -> None:
    kwargs = dict(terrain="rough", terrain_kwargs={"amplitude": 0.12, "start": 0.2},
                  render_mode="rgb_array", width=160, height=120, initial_state="standing")
    env = gym.make("BTSLIPWalker5Link-v0", **kwargs)
    env.reset(seed=1)
    first = env.render()
    env.reset(seed=2)  # new terrain: uploaded to the open render context
    second = env.render()
    fresh = gym.make("BTSLIPWalker5Link-v0", **kwargs)
    fresh.reset(seed=2)
    expected = fresh.render()
    assert not np.array_equal(first, second)
    assert np.array_equal(second, expected)
    env.close()
    fresh.close()


def test_record_video_writes_an_mp4(tmp_path: Path) -> None:
    pytest.importorskip("moviepy")  # gymnasium's RecordVideo writes through moviepy
    env = gym.make("BTSLIPWalker5Link-v0", render_mode="rgb_array", width=160, height=128,
                   max_episode_steps=20)
    env = gym.wrappers.RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda _: True,
                                   disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(np.zeros(4))
        done = terminated or truncated
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


def test_human_mode_needs_a_display_and_says_so() -> None:
    from bipedenv.envs import BTSLIPWalkerEnv
    from bipedenv.envs.base import RENDER_MODES

    if "human" in RENDER_MODES:
        pytest.skip("a display is present: 'human' opens a window")
    # Directly: gymnasium.make would wrap an undeclared "human" in its HumanRendering wrapper.
    with pytest.raises(ValueError, match="needs a display"):
        BTSLIPWalkerEnv(render_mode="human")
