"""bipedenv.stats against known values."""

from __future__ import annotations

import pytest

from bipedenv.stats import iqm, mcnemar_exact, paired, wilson


def test_wilson_matches_the_textbook_interval() -> None:
    # 36 of 100: p +- z sqrt(p q / n + z^2 / 4n^2), centred at (p + z^2 / 2n), over 1 + z^2 / n
    lo, hi = wilson(36, 100)
    assert lo == pytest.approx(0.27271, abs=1e-5) and hi == pytest.approx(0.45765, abs=1e-5)
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0
    with pytest.raises(ValueError, match="successes"):
        wilson(11, 10)


def test_mcnemar_exact_is_a_two_sided_binomial_test() -> None:
    assert mcnemar_exact(0, 0) == 1.0
    # 26 wins, 12 losses: 2 * P(X >= 26 | n=38, p=1/2)
    assert mcnemar_exact(26, 12) == pytest.approx(0.0336, abs=2e-4)
    assert mcnemar_exact(5, 0) == pytest.approx(2 * 0.5**5)
    assert mcnemar_exact(3, 7) == mcnemar_exact(7, 3)


def test_iqm_drops_the_outer_quartiles() -> None:
    assert iqm([0.0, 0.5, 0.6, 10.0]) == pytest.approx(0.55)
    assert iqm([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]) == pytest.approx(4.5)


def test_paired_counts_only_shared_seeds() -> None:
    a = {1: True, 2: True, 3: False, 4: True, 9: True}
    b = {1: True, 2: False, 3: True, 4: False, 5: False}
    c = paired(a, b)
    assert (c.episodes, c.wins, c.losses) == (4, 2, 1)
    assert c.success_a == 0.75 and c.success_b == 0.5
    with pytest.raises(ValueError, match="share no"):
        paired({1: True}, {2: True})
