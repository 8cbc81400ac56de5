import numpy as np
import pytest

from hacaudit.replay import ReplayBuffer


def test_ring_overwrites_oldest():
    b = ReplayBuffer(3, obs_dim=1, action_dim=1, rng=np.random.default_rng(0))
    for i in range(5):
        b.add([i], [0], float(i), [i + 1], 0.9)
    assert len(b) == 3
    assert sorted(b.reward.tolist()) == [2.0, 3.0, 4.0]


def test_add_batch_wraps_and_keeps_newest():
    b = ReplayBuffer(4, 1, 1, np.random.default_rng(0))
    b.add_batch(np.arange(3)[:, None], np.zeros((3, 1)), np.arange(3.0), np.arange(3)[:, None], np.ones(3))
    b.add_batch(np.arange(3, 9)[:, None], np.zeros((6, 1)), np.arange(3.0, 9.0), np.arange(3, 9)[:, None], np.ones(6))
    assert len(b) == 4
    assert sorted(b.reward.tolist()) == [5.0, 6.0, 7.0, 8.0]


def test_sampling_is_seeded():
    def draw(seed):
        b = ReplayBuffer(100, 1, 1, np.random.default_rng(seed))
        for i in range(100):
            b.add([i], [0], float(i), [i], 1.0)
        return b.sample(10)[2].tolist()

    assert draw(1) == draw(1)
    assert draw(1) != draw(2)


def test_empty_buffer_refuses_to_sample():
    with pytest.raises(ValueError):
        ReplayBuffer(2, 1, 1, np.random.default_rng(0)).sample(1)
