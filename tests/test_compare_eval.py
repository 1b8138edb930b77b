"""baselines/compare_eval.py: one policy against the baseline, and several (the seeds of an arm)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from bipedenv.stats import iqm

_SPEC = importlib.util.spec_from_file_location(
    "compare_eval", Path(__file__).parents[1] / "baselines" / "compare_eval.py")
ce = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(ce)


def _eval(path: Path, name: str, successes: list[bool]) -> Path:
    episodes = [{"seed": 2_000_000 + i, "success": s} for i, s in enumerate(successes)]
    path.write_text(json.dumps({"policy": name, "episodes": episodes}))
    return path


def test_one_policy_keeps_its_output(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    a = _eval(tmp_path / "a.json", "a", [True, True, True, False])
    b = _eval(tmp_path / "b.json", "ref", [False, False, True, False])
    assert ce.main([str(a), str(b), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["a"], out["b"], out["wins"], out["losses"]) == ("a", "ref", 2, 0)
    assert ce.main([str(a), str(b)]) == 0
    assert "wins / losses of a: 2 / 0" in capsys.readouterr().out


def test_several_policies_summarise(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    ref = [i % 2 == 0 for i in range(20)]  # 50 %
    rates = {"s0": 18, "s1": 16, "s2": 12, "s3": 20, "s4": 6}
    files = [_eval(tmp_path / f"{k}.json", k, [i < n for i in range(20)])
             for k, n in rates.items()]
    b = _eval(tmp_path / "ref.json", "ref", ref)
    assert ce.main([*map(str, files), str(b), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    summary = out["summary"]
    assert summary["runs"] == 5 and summary["baseline_success"] == 0.5
    assert summary["iqm"] == pytest.approx(iqm([n / 20 for n in rates.values()]))
    assert summary["pooled"] == pytest.approx(sum(rates.values()) / 100)
    assert summary["pooled_gain"] == pytest.approx(sum(rates.values()) / 100 - 0.5)
    assert summary["all_better_p05"] is False  # s4 (30 %) is worse than the baseline
    assert [c["a"] for c in out["comparisons"]] == list(rates)
    assert ce.main([*map(str, files), str(b)]) == 0
    text = capsys.readouterr().out
    assert "| s4 | 30.0% [14.5%, 51.9%] | 3 / 7 | 0.34 |" in text
    assert "every policy better at p < 0.05: no" in text


def test_bad_input_is_named(tmp_path: Path) -> None:
    a = _eval(tmp_path / "a.json", "a", [True])
    with pytest.raises(SystemExit):
        ce.main([str(a)])
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    with pytest.raises(SystemExit, match="bad.json: not a 'bipedenv eval --json' output"):
        ce.main([str(a), str(bad)])
