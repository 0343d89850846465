"""The kernels' threads: pieces by hand, and the same labels and layers with any number of
threads, from one caller or several at once."""

import threading

import numpy as np
import pytest

from drivable import _threads, classify, set_threads
from drivable.sim import build_scene, simulate_sweep


@pytest.fixture(autouse=True)
def _restore():
    yield
    set_threads(None)


def test_ranges_cut_into_contiguous_pieces():
    set_threads(3)
    assert _threads.ranges(10, 1) == [(0, 3), (3, 6), (6, 10)]
    assert _threads.ranges(10, 4) == [(0, 5), (5, 10)]  # pieces of at least 4
    assert _threads.ranges(3, 4) == [(0, 3)]
    assert _threads.ranges(0, 4) == [(0, 0)]
    set_threads(1)
    assert _threads.ranges(10**6, 1) == [(0, 10**6)]
    with pytest.raises(ValueError):
        set_threads(0)


def test_run_pieces_keeps_the_order_of_the_pieces():
    set_threads(4)
    got = _threads.run_pieces(lambda s, e: list(range(s, e)), _threads.ranges(20, 2))
    assert sum(got, []) == list(range(20))


def _big_cloud(n=450_000, seed=3):
    # enough points that every per-point pass and the binning are cut into pieces
    rng = np.random.default_rng(seed)
    pts = np.column_stack(
        [rng.uniform(-30, 30, n), rng.uniform(-30, 30, n), rng.normal(-1.7, 0.03, n)]
    )
    pts[: n // 20, 2] += rng.uniform(0.0, 1.5, n // 20)
    return pts


def _everything(result):
    return [result.point_labels, result.grid.labels, *result.grid.layers.values()]


@pytest.mark.parametrize("which", ["sweep", "cloud"])
def test_same_results_with_any_number_of_threads(which):
    data = simulate_sweep(build_scene("arena", 1), seed=1)[0] if which == "sweep" else _big_cloud()
    set_threads(1)
    one = _everything(classify(data))
    for n in (2, 3, 7):
        set_threads(n)
        for a, b in zip(one, _everything(classify(data))):
            np.testing.assert_array_equal(a, b)


def test_callers_in_several_threads_at_once_get_their_own_results():
    """The live robot's modules are threads: two classifications at once share the pool."""
    set_threads(2)
    clouds = [_big_cloud(seed=s) for s in (4, 5)]
    alone = [classify(c).point_labels for c in clouds]
    got = [None, None]

    def work(k):
        for _ in range(3):
            got[k] = classify(clouds[k]).point_labels

    workers = [threading.Thread(target=work, args=(k,)) for k in (0, 1)]
    for t in workers:
        t.start()
    for t in workers:
        t.join()
    for a, b in zip(alone, got):
        np.testing.assert_array_equal(a, b)


def test_grid_tables_the_same_on_a_tall_grid_whatever_the_threads():
    """Few points on a grid tall enough that the summed-area pass is cut into bands while
    the binning runs on one thread (its cells set to zero when first met, the others as
    filling leaves them): the same tables, heights and counts as one thread's single pass."""
    from drivable.grid import GridSpec, cell_stats

    rng = np.random.default_rng(5)
    pts = np.column_stack(
        [rng.uniform(0, 8, 3000), rng.uniform(0, 120, 3000), rng.normal(0.0, 0.1, 3000)]
    )
    spec = GridSpec((0.0, 0.0), 0.2, (600, 40))
    set_threads(1)
    test = (2, 0.003, 0.1)  # some cells pass the variance test, most do not
    one = cell_stats(pts, spec, variance_test=test)
    fields = ("sat", "z_min", "z_max", "count", "height_variance", "cell")
    fields += ("height_range", "variance_cells")
    assert 0.05 < (one.count > 0).mean() < 0.5  # cells with points, and many without
    assert 0 < (one.variance_cells == 3).sum() < (one.variance_cells == 1).sum()
    for n in (2, 3):
        set_threads(n)
        other = cell_stats(pts, spec, variance_test=test)
        for name in fields:
            np.testing.assert_array_equal(getattr(one, name), getattr(other, name), err_msg=name)
