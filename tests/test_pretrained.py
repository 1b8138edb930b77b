"""The models shipped in ``bipedenv/pretrained``: each loads, fits its env and evaluates on
today's code exactly as it did when its held-out result was measured (docs/results.md §4), bit
for bit on a platform with a record and to within chaos's growth on any other."""

from __future__ import annotations

import json

import numpy as np
import pytest
from platform_canary import platform_canary

from bipedenv.cli import main
from bipedenv.policies import load_pretrained, pretrained_models

SHIPPED = pretrained_models()

# First held-out episodes (seeds 2,000,000+) of `bipedenv eval --policy <run>/model.zip
# --episodes 200 --seed 2000000 --json`: (steps, fall, distance, episode return). Floats are
# bit-exact only on one platform (platform_canary.py), so they are filed by its canary: the
# first set was run on each trained model before it was copied here; the second, on the shipped
# copies on a later platform with unchanged code. A change in the env, the controller or the
# loading that alters what a shipped model does fails here.
OLD_PLATFORM = "f25255ab0820bfe3ac7260665c28f975c45ab54f9b07d7757d983a7042305686"
AMD_EPYC = "850d25cd2f65b65efeba43e009ad85afbc55b54e652d0c9749c48375b78d80cb"
HELD_OUT = {
    OLD_PLATFORM: {
        "push5-command-ppo": [
            (389, "trunk_pitch", 2.3407789188177284, 564.940841645479),
            (1000, "none", 9.101991951279562, 1887.0920593505812),
        ],
        "push7-residual-ppo": [
            (1000, "none", 8.325309279308376, 1821.9736530125547),
            (1000, "none", 7.896830332997383, 1779.2963627581078),
        ],
        "push7-residual-ppo-robust": [
            (1000, "none", 8.061843184895604, 1818.019565734648),
            (1000, "none", 7.898553257779261, 1774.61801268874),
        ],
        "push7-residual-ppo-backward-steps": [
            (1000, "none", 8.374316597445736, 1820.8088865759503),
            (1000, "none", 7.0902221261887926, 1770.5859531204353),
        ],
    },
    AMD_EPYC: {
        "push5-command-ppo": [
            (389, "trunk_pitch", 2.3407789132247796, 564.9408410465763),
            (1000, "none", 9.137093171018055, 1890.5419613921833),
        ],
        "push7-residual-ppo": [
            (1000, "none", 8.325309270942688, 1821.9736496396959),
            (1000, "none", 7.890334242307114, 1778.7894166109406),
        ],
        "push7-residual-ppo-robust": [
            (1000, "none", 8.087399636924358, 1812.2760011468172),
            (1000, "none", 7.913955864279439, 1775.8135094942618),
        ],
        "push7-residual-ppo-backward-steps": [
            (1000, "none", 8.374316610169759, 1820.808894562556),
            (1000, "none", 7.101872628128005, 1772.471723153662),
        ],
    },
}
# Between the two platforms above the same episodes differ by at most 0.4 % in distance and
# return, with the same length and fall: on a platform with no bit-exact record, that much.
CROSS_PLATFORM_RTOL = 0.02


def assert_same_episodes(got: list[tuple], expected: list[tuple], rtol: float) -> None:
    """Same lengths and falls; distances and returns within ``rtol``."""
    assert [g[:2] for g in got] == [e[:2] for e in expected]
    np.testing.assert_allclose([g[2:] for g in got], [e[2:] for e in expected], rtol=rtol)


def test_every_shipped_model_has_its_regression_episodes() -> None:
    assert SHIPPED, "the registry ships no model"
    for record in HELD_OUT.values():
        assert sorted(SHIPPED) == sorted(record)


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_model_loads_and_acts_in_its_env(name: str) -> None:
    policy = load_pretrained(name)
    env = policy.make_env(max_episode_steps=5)
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs)
    assert action.shape == env.action_space.shape and np.all(np.isfinite(action))
    assert env.unwrapped.spec.id == SHIPPED[name].env_id
    env.close()


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_model_evaluates_as_when_it_was_measured(
        name: str, capsys: pytest.CaptureFixture[str]) -> None:
    here = platform_canary()
    assert main(["eval", "--policy", f"pretrained:{name}", "--episodes",
                 str(len(HELD_OUT[OLD_PLATFORM][name])), "--seed", "2000000", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    got = [(e["steps"], e["fall"], e["distance"], e["episode_return"])
           for e in record["episodes"]]
    if here in HELD_OUT:
        assert got == HELD_OUT[here][name]
    # against every other platform's arithmetic: the same episodes, to within chaos's growth
    for platform, expected in HELD_OUT.items():
        if platform != here:
            assert_same_episodes(got, expected[name], CROSS_PLATFORM_RTOL)


def test_platform_records_agree_to_the_cross_platform_tolerance() -> None:
    # the tolerance used on unrecorded platforms must hold between the recorded ones
    old, new = HELD_OUT[OLD_PLATFORM], HELD_OUT[AMD_EPYC]
    for name in SHIPPED:
        assert_same_episodes(new[name], old[name], CROSS_PLATFORM_RTOL / 4)


def test_algorithm_is_read_from_a_bare_model_zip(tmp_path) -> None:
    # no run.json beside it: PPO's policy class is SB3's common ActorCriticPolicy
    import shutil

    from bipedenv.evaluation import _algo_of

    for name, entry in SHIPPED.items():
        bare = tmp_path / name / "model.zip"
        bare.parent.mkdir()
        shutil.copy(entry.model, bare)
        assert _algo_of(bare) == entry.algo
