"""Property-based tests (Hypothesis) of the command line's option parsing: what the parser
accepts it reads exactly, what it refuses it names in one line with exit code 2, and the
exported discrete controller keeps the precision the accepted sample rates promise."""

import contextlib
import io
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from scara_drake import cli
from scara_drake.export import controller_coefficients
from scara_drake.simulation import MAX_DURATION_S

FAST = settings(max_examples=60, deadline=None)
LIMIT_DEG = 320.0
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
PARSER = cli.build_parser()


def _main(argv):
    """(exit code, stdout, stderr) of the CLI, in process."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(argv)
    return code, out.getvalue(), err.getvalue()


def _text(values):
    return ",".join(repr(float(v)) for v in values)


@FAST
@given(st.lists(st.floats(-LIMIT_DEG, LIMIT_DEG), min_size=3, max_size=3))
def test_a_pose_within_the_stoppers_is_read_exactly(q):
    args = PARSER.parse_args(["frf", "--q", _text(q)])
    assert args.q == tuple(float(v) for v in q)


@FAST
@given(st.lists(finite, min_size=3, max_size=3).filter(
    lambda q: any(abs(v) > LIMIT_DEG for v in q)))
def test_a_pose_beyond_the_stoppers_is_one_line_naming_q(q):
    code, out, err = _main(["frf", "--q", _text(q)])
    assert code == 2 and out == "" and err.count("\n") == 1
    assert "argument --q" in err and "320 deg" in err


@FAST
@given(st.one_of(
    st.lists(st.floats(0.1, 100.0), max_size=6).filter(lambda v: len(v) not in (1, 3))
    .map(_text),
    st.lists(st.floats(max_value=0.0), min_size=3, max_size=3).map(_text),
    st.sampled_from(["", "a,b,c", "1,,2", "1;2;3", "nan", "inf,1,1", "1,2,3,", "1 2 3"])))
def test_malformed_limits_are_refused_not_guessed(text):
    """A velocity limit is one positive number or three: anything else is one line naming
    the option (never a partial read, a default, or a traceback)."""
    code, out, err = _main(["simulate", "--v-max", text])
    assert code == 2 and out == "" and err.count("\n") == 1 and "--v-max" in err


@FAST
@given(st.floats(1e-6, MAX_DURATION_S))
def test_durations_up_to_the_limit_are_read_exactly(d):
    assert PARSER.parse_args(["simulate", "--duration", repr(d)]).duration == d


@FAST
@given(st.floats(MAX_DURATION_S, 1e300, exclude_min=True))
def test_durations_beyond_the_limit_are_one_line(d):
    code, _, err = _main(["simulate", "--duration", repr(d)])
    assert code == 2 and err.count("\n") == 1 and "--duration" in err


@settings(max_examples=40, deadline=None)
@given(st.floats(1.0, 1e8), st.sampled_from(["pd", "pd_lowpass", "observer_corrector",
                                            "decentralized"]))
def test_every_accepted_export_rate_keeps_its_precision(rate, structure):
    """Where export accepts a rate, every exported Tustin lowpass keeps its unit DC gain to
    1e-6 (the six significant digits the rate check promises); where it refuses, the CLI
    says so in one line naming --sample-rate-hz."""
    try:
        c = controller_coefficients(structure, sample_rate_hz=rate)
    except ValueError as err:
        assert "sample_rate_hz" in str(err)
        code, _, msg = _main(["export", "--json", "--outer-loop", structure,
                              "--sample-rate-hz", repr(rate)])
        assert code == 2 and msg.count("\n") == 1 and "--sample-rate-hz" in msg
        return
    for key in ("velocity_lowpass", "feedback_lowpass", "corrector"):
        lp = c[key]
        if lp is None:
            continue
        b = np.array([lp["b2"], lp["b1"], lp["b0"]])
        a = np.array([lp["a2"], lp["a1"], lp["a0"]])
        np.testing.assert_allclose(b.sum(axis=0) / a.sum(axis=0), 1.0, rtol=1e-6)


@settings(max_examples=30, deadline=None)
@given(st.floats(100.0, 4000.0), st.sampled_from(["-", "_"]), st.booleans())
def test_config_keys_with_dashes_or_underscores_set_the_same_option(rate, sep, as_string):
    """A configuration file value equals the same flag on the command line."""
    key = sep.join(["sample", "rate", "hz"])
    value = f'"{rate!r}"' if as_string else repr(rate)
    with tempfile.TemporaryDirectory() as d:
        cfg = Path(d) / "c.toml"
        cfg.write_text(f"[export]\n{key} = {value}\n", encoding="utf-8")
        from_file = cli._parse(cli.build_parser(), ["export", "--config", str(cfg)])
    from_flag = cli._parse(cli.build_parser(), ["export", "--sample-rate-hz", repr(rate)])
    assert from_file.sample_rate_hz == from_flag.sample_rate_hz == rate


@pytest.mark.parametrize("text", ["320,320,-320", "-320,0,320"])
def test_the_stoppers_themselves_are_poses(text):
    assert PARSER.parse_args(["loops", "--q", text]).q == [tuple(float(v) for v in
                                                                 text.split(","))]
