"""Chaos maps (analysis.sweep): local vs Dask, worker loss, interrupt and resume, bad input.

The store's integrity and its reading by xarray: tests/analysis/test_map_store.py.

Equalities are bitwise: every grid point is one lane of the same numba kernel doing the same
floating-point operations whatever its block, the block size, the thread count or the process
(power modes are fixed per map, the forcing phase is per lane when omega is an axis), and the
batched 0-1 test repeats zero_one_test's sums in the same order.
"""

import os
import signal

import numpy as np
import pytest

from dwo_env import OscillatorParams
from dwo_env.melnikov import critical_amplitude

from analysis.bifurcation import bifurcation_diagram
from analysis.lyapunov import max_lyapunov
from analysis.map_plot import plot_map
from analysis.map_store import load_map
from analysis.sweep import chaos_map
from analysis.zero_one import zero_one_batch, zero_one_test

distributed = pytest.importorskip("distributed")
pytest.importorskip("xarray")
pytest.importorskip("zarr")

P = OscillatorParams()
MUS = np.array([0.05, 0.24, 0.35])
WS = np.array([0.9, 1.1, 1.3, 1.5])
AXES = {"mu": MUS, "omega": WS}
ONE_OMEGA = {"mu": MUS, "omega": [1.1]}   # omega an axis: the same lane kernel as AXES
ALL = ("lyapunov", "lyapunov_stderr", "zero_one", "well_occupancy", "melnikov_ratio", "x_min",
       "x_max")
SHORT = dict(transient_periods=10, periods=60, progress=False)


def _same(a, b, measures=None):
    for m in measures or [v for v in a.data_vars]:
        np.testing.assert_array_equal(a[m].values, b[m].values, err_msg=m)


@pytest.fixture(scope="module")
def local_map():
    return chaos_map(P, AXES, ALL, block_size=5, **SHORT)


# --------------------------------------------------------------------------- local backend
def test_map_is_labelled_and_points_equal_single_runs(local_map):
    ds = local_map
    assert ds.lyapunov.dims == ("mu", "omega") and ds.lyapunov.shape == (3, 4)
    np.testing.assert_array_equal(ds.mu.values, MUS)
    assert ds.attrs["complete"] == 1 and ds.attrs["periods"] == 60 and ds.attrs["params_p"] == 0.5
    assert bool(ds.done.all())
    for j, w in enumerate(WS):  # a column of the map is a mu sweep at that omega (bitwise)
        d = bifurcation_diagram(P.replace(omega=w), "mu", MUS, x0=0.45, v0=0.1, lyapunov=True,
                                transient_periods=10, periods=60)
        np.testing.assert_array_equal(ds.lyapunov.values[:, j], d.lam)
        if w == 1.3:
            xs = d.x[:, 1]
    i, j = 1, 2
    # the batched 0-1 test repeats zero_one_test's sums in order; 1e-12 allows for the BLAS
    # dot of the final correlation (bitwise equal on this machine)
    assert abs(ds.zero_one.values[i, j] - zero_one_test(xs)) < 1e-12
    assert ds.well_occupancy.values[i, j] == np.mean(xs > 0)
    assert ds.melnikov_ratio.values[i, j] == MUS[i] / critical_amplitude(P, omega=WS[j])
    assert ds.x_min.values[i, j] <= xs.min() and ds.x_max.values[i, j] >= xs.max()
    # the paper's chaos at (0.24, 1.1) and a period-1 orbit at mu = 0.05
    assert ds.lyapunov.sel(mu=0.24, omega=1.1) > 0 and ds.zero_one.sel(mu=0.24, omega=1.1) > 0.8
    assert ds.lyapunov.sel(mu=0.05, omega=1.1) < 0 and ds.zero_one.sel(mu=0.05, omega=1.1) < 0.2


def test_block_size_and_threads_do_not_change_results(local_map):
    one_block = chaos_map(P, AXES, ALL, block_size=512, parallel=False, **SHORT)
    _same(local_map, one_block, ALL)


def test_zero_one_batch_equals_zero_one_test():
    rng = np.random.default_rng(3)
    t = np.arange(400)
    series = np.column_stack([rng.random(400), np.sin(0.7 * t), np.full(400, 0.3),
                              np.cos(2.1 * t) + 0.01 * rng.random(400)])
    k = zero_one_batch(series)
    ref = [zero_one_test(series[:, i]) for i in range(series.shape[1])]
    np.testing.assert_array_equal(k, ref)        # one implementation: the test is a batch of 1
    assert k[0] > 0.9 and abs(k[1]) < 0.2 and k[2] == 0.0
    np.testing.assert_array_equal(zero_one_batch(series, n_c=20, n_cut=30, seed=4),
                                  [zero_one_test(series[:, i], n_c=20, n_cut=30, seed=4)
                                   for i in range(4)])
    bad = series.copy()
    bad[5, 1] = np.nan
    assert np.isnan(zero_one_batch(bad)[1]) and zero_one_batch(bad)[2] == 0.0
    with pytest.raises(ValueError, match="10 samples.*N >= 50"):   # as zero_one_test refuses
        zero_one_batch(series[:10])
    with pytest.raises(ValueError, match="2-D"):
        zero_one_batch(series[:, 0])


def test_p_q_map_with_gamma_equals_q():
    axes = {"p": [0.5, 1.0], "q": [2.5, 3.0]}
    kw = dict(transient_periods=100, periods=100, progress=False)
    ds = chaos_map(P.replace(mu=0.05), axes, ("lyapunov", "melnikov_ratio"), gamma_equals_q=True,
                   **kw)
    assert ds.lyapunov.dims == ("p", "q") and ds.attrs["gamma_equals_q"] == 1
    for i, p in enumerate([0.5, 1.0]):
        for j, q in enumerate([2.5, 3.0]):
            Pij = P.replace(mu=0.05, p=p, q=q, gamma=q)
            assert ds.melnikov_ratio.values[i, j] == 0.05 / critical_amplitude(Pij)
    # the map runs pow() for every point (p, q vary); on a regular orbit it agrees closely with
    # the sqrt fast path of a single run
    assert abs(ds.lyapunov.values[0, 0] - max_lyapunov(P.replace(mu=0.05), 0.45, 0.1, 100, 100)) < 1e-8
    assert np.all(ds.lyapunov.values < 0)
    held = chaos_map(P.replace(mu=0.05), axes, ("melnikov_ratio",), **kw)   # gamma stays 2.5
    assert held.melnikov_ratio.values[0, 1] == 0.05 / critical_amplitude(P.replace(q=3.0))
    assert held.melnikov_ratio.values[0, 1] != ds.melnikov_ratio.values[0, 1]


def test_melnikov_ratio_undefined_is_nan():
    ds = chaos_map(P, {"delta": [-2.0, 1.0], "mu": [0.1, 0.2]}, ("melnikov_ratio",), progress=False)
    assert np.all(np.isfinite(ds.melnikov_ratio.sel(delta=-2.0)))
    assert np.all(np.isnan(ds.melnikov_ratio.sel(delta=1.0)))


def test_closed_loop_with_zero_policy_equals_open_loop():
    from dwo_env.policies import zero_policy

    axes = {"mu": [0.05, 0.24], "omega": [1.1]}
    kw = dict(transient_periods=5, periods=50, d0=1e-8, progress=False)
    m = ("lyapunov", "zero_one", "well_occupancy")
    closed = chaos_map(P, axes, m + ("u_rms",), policy=zero_policy, **kw)
    open_ = chaos_map(P, axes, m, **kw)
    _same(closed, open_, m)
    assert closed.attrs["closed_loop"] == 1 and np.all(closed.u_rms.values == 0)


@pytest.mark.parametrize("axes, measures, match", [
    ({"beta": [1.0]}, ("lyapunov",), "beta"),
    ({"mu": []}, ("lyapunov",), "mu.*empty"),
    ({"mu": [0.1], "omega": [1.0], "p": [0.5]}, ("lyapunov",), "one or two"),
    ({"mu": [0.1]}, ("lyapunov", "entropy"), "entropy"),
    ({"mu": [0.1]}, (), "empty"),
    ({"omega": [1.0, -1.0]}, ("lyapunov",), "omega"),
    ({"mu": [0.1]}, ("u_rms",), "policy"),
])
def test_bad_input_raises_naming_it(axes, measures, match):
    with pytest.raises(ValueError, match=match):
        chaos_map(P, axes, measures, progress=False)


def test_zero_one_needs_enough_periods():
    with pytest.raises(ValueError, match="zero_one.*periods"):
        chaos_map(P, {"mu": [0.1]}, ("zero_one",), periods=20, progress=False)


# --------------------------------------------------------------------------- store and resume
def test_interrupt_and_resume_from_store(tmp_path, local_map):
    store = tmp_path / "map.zarr"
    part = chaos_map(P, AXES, ALL, block_size=5, store=store, max_blocks=1, **SHORT)
    assert part.attrs["complete"] == 0 and part.attrs["n_blocks_done"] == 1
    # blocks of at most 5 points are whole rows of 4 omegas: 3 blocks
    assert part.attrs["n_blocks"] == 3 and part.done.values.tolist() == [[1] * 4, [0] * 4, [0] * 4]
    assert np.isnan(part.lyapunov.values[1:]).all() and np.isfinite(part.lyapunov.values[0]).all()
    # an exception (here from the monitoring callback) interrupts the next run after one block
    def stop(block, n_done, n_total):
        raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        chaos_map(P, AXES, ALL, block_size=5, store=store, on_block=stop, **SHORT)
    assert load_map(store).attrs["n_blocks_done"] == 2
    computed = []
    full = chaos_map(P, AXES, ALL, block_size=5, store=store,
                     on_block=lambda b, n, t: computed.append(b), **SHORT)
    assert computed == [2]                       # blocks 0 and 1 were not recomputed
    _same(full, local_map, ALL + ("done",))
    _same(load_map(store), local_map, ALL + ("done",))


def test_store_of_another_map_is_refused(tmp_path):
    store = tmp_path / "m.zarr"
    chaos_map(P, ONE_OMEGA, ("lyapunov",), store=store, **SHORT)
    with pytest.raises(ValueError, match="different map.*periods"):
        chaos_map(P, ONE_OMEGA, ("lyapunov",), store=store, **dict(SHORT, periods=61))
    ds = chaos_map(P, ONE_OMEGA, ("lyapunov",), store=store, overwrite=True,
                   **dict(SHORT, periods=61))
    assert ds.attrs["periods"] == 61 and load_map(store).attrs["periods"] == 61


# --------------------------------------------------------------------------- Dask backend
def test_dask_map_equals_local_map(client, local_map, tmp_path):
    ds = chaos_map(P, AXES, ALL, block_size=5, client=client, **SHORT)
    assert ds.attrs["backend"] == "dask"
    _same(ds, local_map, ALL + ("done",))
    # a map interrupted here resumes on the cluster from the same store
    store = tmp_path / "m.zarr"
    chaos_map(P, AXES, ALL, block_size=5, store=store, max_blocks=1, **SHORT)
    ds = chaos_map(P, AXES, ALL, block_size=5, store=store, client=client, **SHORT)
    _same(ds, local_map, ALL + ("done",))
    # interrupted on the cluster (the pending tasks are cancelled), resumed by address
    store = tmp_path / "m2.zarr"

    def stop(block, n_done, n_total):
        raise RuntimeError("stop")
    with pytest.raises(RuntimeError, match="stop"):
        chaos_map(P, AXES, ALL, block_size=5, store=store, client=client, on_block=stop, **SHORT)
    assert load_map(store).attrs["n_blocks_done"] == 1
    computed = []
    ds = chaos_map(P, AXES, ALL, block_size=5, store=store, client=client.scheduler.address,
                   on_block=lambda b, n, t: computed.append(b), **SHORT)
    assert len(computed) == 2
    _same(ds, local_map, ALL + ("done",))


def test_closed_loop_map_on_dask_equals_local(client):
    from dwo_env.policies import from_callable

    policy = from_callable(lambda obs: -0.5 * obs[:, 1:2])   # pickled into every task
    kw = dict(transient_periods=5, periods=50, block_size=1, progress=False, policy=policy,
              control={"u_max": 0.05})
    m = ("lyapunov", "zero_one", "u_rms")
    here = chaos_map(P, {"mu": [0.05, 0.24]}, m, **kw)
    there = chaos_map(P, {"mu": [0.05, 0.24]}, m, client=client, **kw)
    _same(here, there, m)
    assert np.all(here.u_rms.values > 0)


def test_killed_worker_costs_only_its_blocks(client):
    axes = {"mu": np.linspace(0.05, 0.4, 8), "omega": np.linspace(0.9, 1.5, 6)}
    kw = dict(transient_periods=20, periods=60, block_size=3, progress=False)
    m = ("lyapunov", "zero_one")
    pids = client.run(os.getpid)
    killed = []

    def kill_one(block, n_done, n_total):
        if killed:
            return
        busy = [w for w, keys in client.processing().items() if keys]
        assert busy, "no block in flight to kill"
        killed.append(busy[0])
        os.kill(pids[busy[0]], signal.SIGKILL)

    ds = chaos_map(P, axes, m, client=client, on_block=kill_one, **kw)
    ref = chaos_map(P, axes, m, **kw)
    _same(ds, ref, m + ("done",))
    assert ds.attrs["complete"] == 1

    def entries_into_processing(dask_scheduler):
        counts = {}
        for t in dask_scheduler.transition_log:
            key = t[0]
            if isinstance(key, str) and key.startswith("chaos_map-block") and t[2] == "processing":
                counts[key] = counts.get(key, 0) + 1
        return counts

    counts = client.run_on_scheduler(entries_into_processing)
    rerun = {k for k, c in counts.items() if c > 1}
    # what the kill cost, as the scheduler recorded it when it removed the worker (no timing:
    # the "remove-worker" event lists the tasks it was processing and the results it held)
    removed = [msg for _, msg in client.get_events("all")
               if isinstance(msg, dict) and msg.get("action") == "remove-worker"
               and msg.get("worker") == killed[0]]
    assert len(removed) == 1, removed
    lost = set(removed[0]["processing-tasks"]) | set(removed[0]["lost-computed-tasks"])
    # the blocks that were assigned to (or held by) the killed worker ran again, no others
    assert rerun and rerun <= lost, (rerun, lost)
    client.wait_for_workers(2, timeout=60)


# --------------------------------------------------------------------------- plotting
def test_plot_map_draws_the_melnikov_curve(local_map):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ax = plot_map(local_map, "lyapunov")
    assert ax.get_xlabel() == r"$\omega$" and ax.get_ylabel() == r"$\mu$"
    (line,) = [ln for ln in ax.get_lines() if "Melnikov" in ln.get_label()]
    w, muc = line.get_data()
    np.testing.assert_allclose(muc, critical_amplitude(P, omega=w))
    ax1 = plot_map(local_map.sel(omega=1.1), "lyapunov")
    assert ax1.get_xlabel() == r"$\mu$"
    with pytest.raises(ValueError, match="entropy"):
        plot_map(local_map, "entropy")
    plt.close("all")
