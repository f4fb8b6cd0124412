"""Seeded fuzz of the wire codecs: any bytes decode to a usable sample or raise MalformedMessage,
never anything else (a node would die on another exception)."""

import math
import random
import time

from quad_rbf_ipid.messages import (
    DEFAULT_ODOMETRY_LIMITS, MalformedMessage, OdometryCodec, RotorSpeedsCodec, rotor_command_problem,
)

SEED = 20261215
BUDGET_S = 2.0


def _mutations(rng: random.Random, good: bytes):
    """Flipped bits, random bytes, truncations, extensions, random buffers."""
    yield good
    for _ in range(4000):
        b = bytearray(good)
        kind = rng.randrange(5)
        if kind == 0:
            for _ in range(rng.randint(1, 4)):
                i = rng.randrange(len(b))
                b[i] ^= 1 << rng.randrange(8)
        elif kind == 1:
            for _ in range(rng.randint(1, 8)):
                b[rng.randrange(len(b))] = rng.randrange(256)
        elif kind == 2:
            b = b[:rng.randrange(len(b))]
        elif kind == 3:
            b += bytes(rng.randrange(256) for _ in range(rng.randint(1, 64)))
        else:
            b = bytearray(rng.randrange(256) for _ in range(rng.randint(0, 2 * len(good))))
        yield bytes(b)


def test_odometry_decode_never_raises_anything_but_malformed():
    rng = random.Random(SEED)
    codec = OdometryCodec()
    good = codec.encode(1_234_000_000, (0.3, 0.2, 1.0, 0.05, 0.035, 0.1, 0.1, -0.2, 0.3, 0.01, 0.02, 0.03))
    end = time.monotonic() + BUDGET_S
    ok = bad = 0
    lim = DEFAULT_ODOMETRY_LIMITS
    for buf in _mutations(rng, good):
        if time.monotonic() > end:
            break
        try:
            ns, s = codec.decode(buf)
        except MalformedMessage:
            bad += 1
            continue
        ok += 1
        assert ns >= 0 and all(math.isfinite(v) for v in s)
        assert max(abs(v) for v in s[:3]) <= lim.position_m
    assert ok >= 1 and bad >= 100, (ok, bad)


def test_rotor_speeds_decode_never_raises_anything_but_malformed():
    rng = random.Random(SEED + 1)
    codec = RotorSpeedsCodec()
    good = codec.encode_speeds(7_000_000, (80.0, 81.0, 82.0, 83.0))
    end = time.monotonic() + BUDGET_S
    ok = bad = 0
    for buf in _mutations(rng, good):
        if time.monotonic() > end:
            break
        try:
            ns, w = codec.decode_speeds(buf)
            why = rotor_command_problem(w, 1650.0)
        except MalformedMessage:
            bad += 1
            continue
        if why is None:
            ok += 1
            assert ns >= 0 and len(w) == 4 and all(math.isfinite(v) and abs(v) <= 1650.0 for v in w)
        else:
            bad += 1
    assert ok >= 1 and bad >= 100, (ok, bad)
