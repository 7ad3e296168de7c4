"""NumPy's own outputs for envs/tests/numpy_rng.rs: SeedSequence states, PCG64's raw
64-bit words, and a mixed stream of Generator draws (random, uniform, integers of small, 32-bit
and 64-bit ranges) from np.random.default_rng(seed), for several seeds. Every number is written
as a decimal string (floats as their IEEE-754 bits) so that nothing is rounded in JSON.

    python3 scripts/numpy_rng_golden.py > envs/tests/data/numpy_rng.json
"""

import json
import struct

import numpy as np

SEEDS = [0, 1, 5, 42, 123, 2**32 + 7, 2**64 + 3, 2**127 + 11]
# (kind, low, high) for each draw of the mixed stream.
DRAWS = (
    [("random", 0, 0)] * 3
    + [("uniform", -5, 5)] * 3
    + [("integers", 0, 10)] * 5
    + [("random", 0, 0)]
    + [("integers", -3, 1_000_000)] * 3
    + [("integers", 0, 2**32)] * 2
    + [("integers", 7, 2**40)] * 3
    + [("uniform", 0.5, 2.5)]
    + [("integers", 0, 1)]
    + [("integers", 1, 3)] * 4
    + [("integers", -(2**62), 2**62)] * 2
)


def bits(x):
    return str(struct.unpack("<Q", struct.pack("<d", float(x)))[0])


def case(seed):
    ss = np.random.SeedSequence(seed)
    raw = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed))).bit_generator.random_raw(6)
    rng = np.random.default_rng(seed)
    stream = []
    for kind, low, high in DRAWS:
        if kind == "random":
            stream.append([kind, "0", "0", bits(rng.random())])
        elif kind == "uniform":
            stream.append([kind, bits(low), bits(high), bits(rng.uniform(low, high))])
        else:
            stream.append([kind, str(low), str(high), str(int(rng.integers(low, high)))])
    return {
        "seed": str(seed),
        "state_u64": [str(int(w)) for w in ss.generate_state(4, np.uint64)],
        "state_u32": [str(int(w)) for w in ss.generate_state(5, np.uint32)],
        "raw": [str(int(w)) for w in raw],
        "stream": stream,
    }


print(json.dumps({"numpy": np.__version__, "cases": [case(s) for s in SEEDS]}, indent=1))
