"""Review 23: today's changes read against the code (twin loop options, the band's wording,
make_zoh's offset)."""

from __future__ import annotations

import pytest

from scara_drake import calibration
from scara_drake.analysis import check_requirements


def test_check_requirements_names_model_params_from_the_twins_loop_options():
    """twin_loop_options() carries model_params, which check_requirements builds itself (the
    worst case around plant_params): README and the docstring said it took them, and it
    failed with TypeError 'got multiple values for keyword argument model_params'."""
    opts = calibration.twin_loop_options()
    with pytest.raises(ValueError, match="model_params"):
        check_requirements("pd", configurations={"folded": [0, 0, 0]}, **opts)


def test_check_requirements_takes_the_twins_loop_options_without_model_params():
    """What README says: the twin's plant, flexible modes and amplifier gain reach the loop."""
    opts = {k: v for k, v in calibration.twin_loop_options().items() if k != "model_params"}
    cfg = {"folded": [0.0, 0.0, 0.0]}
    twin = check_requirements("pd_lowpass", configurations=cfg, **opts)
    no_amp = {k: v for k, v in opts.items() if k != "ktau2dac_amplifier"}
    other = check_requirements("pd_lowpass", configurations=cfg, **no_amp)
    assert twin.min_bandwidth_hz != pytest.approx(other.min_bandwidth_hz, rel=1e-6)


def test_the_band_is_worded_as_the_code_measures_it():
    """The settling band is |e| < 8e-5 rad (scara_drake/settling.py): on the report's encoder
    |e| <= 50 counts. '|e| < 50 counts' / 'below 50 (encoder) counts' leave a joint resting
    on 50 counts outside, which the code counts inside; they may only appear as history
    (the former measure). Before: trajectory/profiles.py, studies/time_domain.py's printed
    note, testing's assert_tracks and docs/calibration.md ('metrics() still uses')."""
    import re
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    files = [root / "README.md", *sorted((root / "docs").glob("*.md")),
             *sorted((root / "scara_drake").rglob("*.py"))]
    wrong = re.compile(r"(\|e\| <|below|stays <) 50 (encoder )?counts")
    history = re.compile(r"until 20\d\d|former|took|\bwas\b", re.I)
    bad = []
    for path in files:
        lines = path.read_text().splitlines()
        for k, line in enumerate(lines):
            # a hit's sentence may start on the line before (wrapped text)
            if wrong.search(line) and not history.search(lines[k - 1] + line):
                bad.append(f"{path.relative_to(root)}:{k + 1}: {line.strip()}")
    assert not bad, "\n".join(bad)


# review 23: make_zoh converted offset with float(), not validators.number_or_nan as
# check_period and the delays do: text, bytes and a bool were taken (True: a 1 s first latch)
@pytest.mark.parametrize("offset", ["1e-4", b"1e-4", True])
def test_make_zoh_refuses_an_offset_given_as_text_or_a_bool(offset):
    from scara_drake.systems.hardware import make_zoh
    with pytest.raises(ValueError, match="offset"):
        make_zoh(1e-3, offset=offset)
