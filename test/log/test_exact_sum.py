"""The compiled exact sum (host/native/exact_sum.c) against math.fsum, another implementation of
the correctly rounded sum: the same bits on sums that cancel, that span the exponent range, that
round half-way across partials, and on sums of zeros; math.fsum's own rules for a term that is not
finite and for an overflow."""

import math

import numpy as np
import pytest

from omnitrack.logs import metric_registry, native


def _cases():
    rng = np.random.default_rng(7)
    for trial in range(2000):
        n = int(rng.integers(0, 80))
        kind = trial % 6
        if kind == 0:
            yield rng.normal(size=n)
        elif kind == 1:  # the whole exponent range
            yield rng.normal(size=n) * 10.0 ** rng.integers(-300, 300, size=n)
        elif kind == 2:  # pairs that cancel, in any order, around a tiny rest
            b = rng.normal(size=n // 2) * 10.0 ** rng.integers(-20, 20, size=n // 2)
            a = np.concatenate([b, -b, [1e-30 * rng.normal()]])
            rng.shuffle(a)
            yield a
        elif kind == 3:  # exact multiples of powers of two: half-way cases
            yield rng.integers(-3, 4, size=n) * 2.0 ** rng.integers(-1074, 1000, size=n)
        elif kind == 4:
            yield np.array([1.0, 1e100, 1.0, -1e100] * (n // 4 + 1))
        else:  # half-way between two doubles, broken by a third term of either sign
            yield np.array([1.0, 2.0**-53, float(rng.choice([-1, 1])) * 2.0**-106])


def test_the_compiled_sum_has_the_bits_of_math_fsum():
    assert native.library() is not None, "make builds build/host/libomnitrack_logs.so"
    for a in _cases():
        got, want = native.exact_sum(a), math.fsum(a.tolist())
        assert got is not None
        assert (got, math.copysign(1.0, got)) == (want, math.copysign(1.0, want)), a.tolist()


@pytest.mark.parametrize(
    "terms", [[math.inf, 1.0], [math.nan], [-math.inf, math.inf], [1e308, 1e308, -1e308]]
)
def test_terms_that_need_math_fsums_rules_are_left_to_it(terms):
    assert native.exact_sum(np.array(terms)) is None
    try:
        want = math.fsum(terms)
    except (OverflowError, ValueError) as exc:
        with pytest.raises(type(exc)):
            metric_registry._fsum(terms)
        return
    got = metric_registry._fsum(terms)
    assert (math.isnan(got) and math.isnan(want)) or got == want


def test_sums_of_zeros_are_positive_zero_as_math_fsums():
    for terms in ([-0.0], [-0.0, -0.0], [], [0.0, -0.0]):
        got = native.exact_sum(np.array(terms, dtype=float))
        assert got == 0.0 and math.copysign(1.0, got) == math.copysign(1.0, math.fsum(terms))
