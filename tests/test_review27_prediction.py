"""Review 27 of the twin's prediction intervals (scara_drake/calibration/prediction.py,
docs/calibration.md "How far to trust a prediction"): the numbers the text states,
recomputed from the shipped file by hand (binomial sums, the normal quantiles of LEVELS,
j C j^T + s^2 from the raw TOML); a held effect kept by predict; README's code fences.
"""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from scara_drake.calibration import prediction as pr
from scara_drake.calibration.effects import EFFECTS
from tests.test_calibration_prediction import EFF, HELD, TARGETS, X_TRUE, Recording, _values

ROOT = Path(__file__).resolve().parents[1]


def _binom_cdf(k: int, n: int, p: float) -> float:
    return sum(math.comb(n, i) * p ** i * (1 - p) ** (n - i) for i in range(k + 1))


def _section() -> str:
    text = (ROOT / "docs" / "calibration.md").read_text(encoding="utf-8")
    start = text.index("## How far to trust a prediction")
    return " ".join(text[start:text.index("\n## ", start + 1)].split())


def test_every_code_fence_in_readme_and_docs_closes_on_a_bare_fence():
    """CommonMark: a closing fence carries no text; a fence followed by prose does not
    close, and the rest of the page renders as code (README's prediction example did)."""
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        inside = None
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
            m = re.match(r"^ {0,3}(`{3,}|~{3,})(.*)$", line)
            if not m:
                continue
            if inside is None:
                inside = n
            else:
                assert not m.group(2).strip(), f"{path.name}:{n}: fence of line {inside} " \
                                               f"not closed: {line[:60]!r}"
                inside = None
        assert inside is None, f"{path.name}: fence of line {inside} never closed"


def test_predict_evaluates_at_the_posterior_s_held_effects_and_the_file_keeps_them(tmp_path):
    """posterior_covariance holds an unfitted effect at its given value; predict must
    evaluate the held-out targets there too, not at the library's default."""
    v = {**_values(X_TRUE), "coulomb_wrist": 0.05}
    post = pr.posterior_covariance(v, effects=EFF, targets=TARGETS, evaluator=Recording(),
                                   progress=False)
    ev = Recording()
    pred, J = pr.predict(HELD, posterior=post, evaluator=ev, progress=False)
    assert [c.get("coulomb_wrist") for c in ev.calls] == [0.05] * 4
    assert post.fixed == {"coulomb_wrist": 0.05}
    pr.write_prediction(tmp_path / "p.toml", post, pred, J, {})
    assert pr.posterior_of(tmp_path / "p.toml").fixed == {"coulomb_wrist": 0.05}
    assert pr.posterior_of().fixed == {}         # the shipped twin fits all 16


def test_the_shipped_sigmas_are_j_c_j_plus_s2_of_the_raw_file():
    raw = tomllib.loads(pr.PREDICTION_FILE.read_text(encoding="utf-8"))
    C = np.array(raw["posterior"]["covariance"])
    s2 = raw["posterior"]["residual_variance"]
    p = pr.twin_prediction()
    for name, row in raw["targets"].items():
        j = np.array(row["jacobian"])
        assert p.sigma[name] == pytest.approx(math.sqrt(j @ C @ j + s2), rel=1e-12)
        floor = 0.05 if row["unit"] == "s" else 0.0
        assert row["residual"] == pytest.approx(
            math.log((row["ours"] + floor) / (row["report"] + floor)), abs=1e-12)


def test_docs_state_the_shipped_prediction_s_numbers():
    d = _section()
    p = pr.twin_prediction()
    post = pr.posterior_of()
    n = len(p.targets)
    s = p.residual_scale
    z68, z95 = pr.LEVELS[0.68], pr.LEVELS[0.95]
    k68, k95 = p.count_inside(0.68), p.count_inside(0.95)
    assert f"Inside 68 %: {k68} of {n}" in d and f"inside 95 %: {k95} of {n}" in d
    assert f"s = {s:.3f}: a factor {math.exp(s):.2f}" in d
    assert f"ours x/ {math.exp(z95 * s):.1f}" in d
    assert (f"{k95} or fewer of {n} at 95 % has probability "
            f"{_binom_cdf(k95, n, 0.95):.2f}, {k68} or fewer at 68 % "
            f"{_binom_cdf(k68, n, 0.68):.2f}") in d
    # review 27's reading: the prior's share of C
    sd = np.sqrt(np.diagonal(post.covariance))
    prior_sd = np.array([s * (EFFECTS[e].coord_bounds[1] - EFFECTS[e].coord_bounds[0])
                         for e in post.effects]) / math.sqrt(post.prior_weight)
    assert int((sd > 0.9 * prior_sd).sum()) == 10 and "ten effects keep" in d
    # the secant jump's interval, and the 68 % count on s alone
    m7 = "table_6_4.m7.shoulder.settling"
    assert f"0 to {p.interval(m7, 0.95)[1]:.0f} s (68 %: 0 to {p.interval(m7, 0.68)[1]:.0f} s)" \
        in d
    assert p.inside(0.68)[m7] and abs(p.residual[m7]) > z68 * s
    on_s = sum(abs(p.residual[t.name]) <= z68 * s for t in p.targets)
    assert f"on s alone it is outside, and {on_s} of {n}" in d
    # the settling times at 0 the post-run fix counted, and the first run's count
    m6 = "table_6_4.m6.elbow.settling"
    assert p.ours[m6] == 0.0 and abs(p.residual[m6]) < z68 * 0.02
    first = k95 - sum(p.inside(0.95)[t.name] for t in p.targets
                      if t.is_settling and p.ours[t.name] == 0.0)
    assert f"first run's {first} of {n} at 95 % has binomial probability " \
           f"{_binom_cdf(first, n, 0.95):.3f}" in d
    # the held-out scatter against s
    r = np.array([p.residual[t.name] for t in p.targets])
    z2 = float(np.mean((r / np.array([p.sigma[t.name] for t in p.targets])) ** 2))
    from scipy.stats import chi2
    assert (f"square is {math.sqrt(np.mean(r ** 2)):.2f} against s = {s:.3f} (a factor "
            f"{math.exp(math.sqrt(np.mean(r ** 2))):.1f} against {math.exp(s):.2f}), the "
            f"mean of (residual / sigma)^2 {z2:.2f} (chi-square on {n} independent "
            f"targets: probability {chi2.sf(z2 * n, n):.3f})") in d


def test_readme_s_statement_of_the_jumps_is_the_shipped_file_s():
    from pathlib import Path

    text = " ".join((Path(__file__).resolve().parents[1] / "README.md").read_text().split())
    p = pr.twin_prediction()
    assert p.secant_dominated() == ("table_6_4.m7.shoulder.settling",
                                    "table_6_4.m8.wrist.settling")
    assert "(the m7 shoulder and m8 wrist settling; m7 shoulder's 95 %: 0 to 4259 s)" in text
    lo, hi = p.interval("table_6_4.m7.shoulder.settling")
    assert (lo, round(hi)) == (0.0, 4259)
    # widened: sigma above 1 (s 0.928) without being dominated
    wide = [t.name for t in p.targets if p.sigma[t.name] > 1.0
            and t.name not in p.secant_dominated()]
    assert wide == ["table_6_4.m7.elbow.settling", "table_6_4.m7.wrist.settling"]
    assert "two more settling times (m7 elbow and wrist)" in text
