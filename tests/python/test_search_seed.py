# One seed for a run's random choices: Index(seed=...) and incremental(seed=...) fill a spec's seed
# parameter left at 0, and refuse a seed above 2^53-1 (it would lose digits in JSON readers).
import pytest

import vpr
from conftest import random_set

MAX_SEED = 2**53 - 1


def test_the_seed_reaches_the_method_and_the_spec_keeps_its_own():
    s = random_set(images=3)
    for spec, seed, expected in (("lsh", 11, 11), ("lsh:seed=4", 11, 4), ("lsh", MAX_SEED, MAX_SEED)):
        index = vpr.Index(spec, seed=seed)
        index.add(s)
        assert index.params["seed"] == expected


@pytest.mark.parametrize("seed", [MAX_SEED + 1, 2**64 - 1])
def test_a_seed_above_2_to_the_53_is_refused_not_masked(seed):
    with pytest.raises(ValueError, match=r"method 'lsh': seed \d+ is out of range: a seed is 0 to 2\^53-1"):
        vpr.Index("lsh", seed=seed)
    with pytest.raises(ValueError, match="out of range"):
        vpr.incremental(random_set(images=3), "bf", seed=seed)
