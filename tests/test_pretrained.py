"""The models shipped in ``bipedenv/pretrained``: each loads, fits its env and evaluates on
today's code exactly as it did when its held-out result was measured (docs/results.md §4)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bipedenv.cli import main
from bipedenv.policies import load_pretrained, pretrained_models

SHIPPED = pretrained_models()

# First held-out episodes (seeds 2,000,000+) of `bipedenv eval --policy <run>/model.zip
# --episodes 200 --seed 2000000 --json`, run on the trained model before it was copied here:
# (steps, fall, distance, episode return). A change in the env, the controller or the loading
# that alters what a shipped model does fails here.
HELD_OUT = {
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
}


def test_every_shipped_model_has_its_regression_episodes() -> None:
    assert SHIPPED, "the registry ships no model"
    assert sorted(SHIPPED) == sorted(HELD_OUT)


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
    expected = HELD_OUT[name]
    assert main(["eval", "--policy", f"pretrained:{name}", "--episodes", str(len(expected)),
                 "--seed", "2000000", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    got = [(e["steps"], e["fall"], e["distance"], e["episode_return"])
           for e in record["episodes"]]
    assert got == expected


def test_algorithm_is_read_from_a_bare_model_zip(tmp_path) -> None:
    # no run.json beside it: PPO's policy class is SB3's common ActorCriticPolicy
    import shutil

    from bipedenv.evaluation import _algo_of

    for name, entry in SHIPPED.items():
        bare = tmp_path / name / "model.zip"
        bare.parent.mkdir()
        shutil.copy(entry.model, bare)
        assert _algo_of(bare) == entry.algo
