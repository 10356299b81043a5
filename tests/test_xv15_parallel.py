"""XV15Plant(workers=n): large batches on several processes, bit-identical to one process."""
import numpy as np
import pytest

from tilt_model.xv15 import XV15Plant, trim


def test_two_workers_give_the_same_numbers_bit_for_bit():
    base = trim(60.0, 30.0).inputs
    rng = np.random.default_rng(11)
    X = np.tile(base, (2 * XV15Plant.parallel_min + 77, 1))
    X[:, 6] += rng.uniform(-15, 15, X.shape[0])
    X[:, 12] = rng.uniform(-15, 15, X.shape[0])
    X[:, 1] = rng.uniform(-1, 1, X.shape[0])
    one = XV15Plant().evaluate_batch(X)
    two = XV15Plant(workers=2).evaluate_batch(X)
    np.testing.assert_array_equal(one.outputs, two.outputs)
    np.testing.assert_array_equal(one.ok, two.ok)


def test_workers_must_be_positive():
    with pytest.raises(ValueError, match="at least 1"):
        XV15Plant(workers=0)
