"""Hypothesis settings and strategies shared by the fuzz suites.

``make test`` runs every fuzzed surface with :data:`EXAMPLES` cases (500); ``make fuzz``
sets ``ARM_FUZZ_EXAMPLES`` (20,000 by default) for a longer search.  A failing case is
printed with the blob that reproduces it (``@reproduce_failure``) and the seed of the
run (``--hypothesis-seed``).
"""

from __future__ import annotations

import math
import os

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

EXAMPLES = int(os.environ.get("ARM_FUZZ_EXAMPLES", "500"))

FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    print_blob=True,
    database=None,  # every run searches afresh: no state carried between CI runs
    suppress_health_check=[
        HealthCheck.too_slow,
        HealthCheck.function_scoped_fixture,
        HealthCheck.data_too_large,
    ],
)

# any value a parameter, a YAML field or a JSON field could be given
SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e308, -1e-320]),
    st.text(max_size=30),
    st.sampled_from(["", "joint", "obstacle", "x", "y", "theta", "mujoco", "[]", "nan"]),
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=8), st.dictionaries(st.text(max_size=10), inner, max_size=4)
    ),
    max_leaves=12,
)


@st.composite
def damaged(draw, valid: bytes) -> bytes:
    """``valid`` bytes damaged: truncated, bytes flipped or inserted, a sequence length
    made huge, or replaced by random bytes."""
    kind = draw(st.sampled_from(["random", "truncated", "flipped", "inserted", "huge", "valid"]))
    data = bytearray(valid)
    if kind == "random":
        return draw(st.binary(max_size=512))
    if kind == "truncated":
        return bytes(data[: draw(st.integers(0, max(0, len(data) - 1)))])
    if kind == "flipped":
        for _ in range(draw(st.integers(1, 8))):
            i = draw(st.integers(0, len(data) - 1))
            data[i] ^= draw(st.integers(1, 255))
        return bytes(data)
    if kind == "inserted":
        i = draw(st.integers(0, len(data)))
        return bytes(data[:i]) + draw(st.binary(min_size=1, max_size=16)) + bytes(data[i:])
    if kind == "huge":
        # a uint32 at an aligned offset after the encapsulation header set to a huge count
        i = 4 + 4 * draw(st.integers(0, max(0, (len(data) - 8) // 4)))
        big = draw(st.sampled_from([0xFFFFFFFF, 0x7FFFFFFF, 0x10000000, 1 << 20]))
        data[i : i + 4] = big.to_bytes(4, "little")
        return bytes(data)
    return bytes(data)
