"""Audit 9: the hardware-boundary blocks refuse bad inputs with a ValueError naming the
value, before Drake's own assertions end the process (they reach Python as SystemExit,
which neither ``except Exception`` nor pytest.raises(ValueError) catches)."""

from __future__ import annotations

import math

import pytest

from scara_drake.systems.hardware import make_dac, make_quantizer, make_zoh


@pytest.mark.parametrize("offset", [-1e-4, math.nan, math.inf, "soon"])
def test_zoh_refuses_an_offset_that_is_not_a_non_negative_time(offset):
    """Before: -1e-4 s and NaN failed Drake's 'offset_sec >= 0.0' (SystemExit)."""
    with pytest.raises(ValueError, match=r"offset must be a finite non-negative .*got "
                       + repr(offset).replace("(", r"\(")):
        make_zoh(1e-3, 3, offset=offset)


@pytest.mark.parametrize("make", [lambda n: make_zoh(1e-3, n),
                                  lambda n: make_quantizer(1e-6, n),
                                  lambda n: make_dac((131.0,), size=n)])
@pytest.mark.parametrize("size", [0, -1, True, 2.5])
def test_blocks_refuse_a_size_that_is_not_a_positive_integer(make, size):
    """Before: make_zoh(T, -1) and make_quantizer(step, 0) ended the process (Drake's
    'vector_size != -1' / 'input_size_ > 0')."""
    with pytest.raises(ValueError, match=rf"size must be a positive integer .*got {size!r}"):
        make(size)


def test_valid_offsets_and_sizes_still_build():
    assert make_zoh(5e-4, 1, offset=0.0).offset() == 0.0
    assert make_zoh(2e-3, 4, offset=1.3e-3).offset() == pytest.approx(1.3e-3)
    assert make_quantizer(2 * math.pi / 1e6, 2).get_input_port(0).size() == 2
