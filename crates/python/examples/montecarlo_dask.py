"""A Monte Carlo over units, one task per unit, run serially or on a Dask cluster.

Each unit deviates from the design unit by the deviations `cargo xtask montecarlo`
draws (``gw.draw_deviations``, the same seeded stream), is calibrated on its own
simulated rate table (``gw.campaign``, the paper grid), gets its own networks
(``gw.train``, seed ``gw.derive_seed(seed, 1000 + i)`` as in the command) and is
evaluated on random single-axis conditions against its true rates. A task depends
only on (index, settings), so the results are the same bits whichever machine runs
it, serially or distributed::

    python montecarlo_dask.py --units 8                        # serial
    python montecarlo_dask.py --units 8 --workers 2            # LocalCluster
    python montecarlo_dask.py --units 100 --scheduler tcp://host:8786   # a cluster

The workers need the ``gyrowheel`` package installed (the same build), this file
importable (``client.upload_file("montecarlo_dask.py")`` sends it) and the settings
file at the same path (or pass ``train=None`` for the built-in settings).
"""

import argparse

import numpy as np

import gyrowheel as gw


def one_unit(index, n_units, seed=2017, deviation=0.10, train=None, n_eval=100, rate_max=0.05):
    """Unit `index` of `n_units`: its p95 and max single-axis rate error (rad/s) and
    its model (a `gw.Model`, pickled back to the caller)."""
    dev = gw.draw_deviations(n_units, deviation, seed)[index]
    unit = gw.Unit.design_unit().deviated(f"mc-{index + 1:03}", dev)
    _, fits = gw.campaign(unit, "paper")
    model = gw.train(fits, settings=train, seed=gw.derive_seed(seed, 1000 + index), accuracy=False)
    # conditions inside the model's envelope (the grid's tilts, sector of tilt
    # directions and spin rates), from this unit's own stream
    rng = np.random.default_rng([seed, index])
    env = model.envelope
    tilt = 0.9 * env["tilt_max"] * np.sqrt(rng.uniform(0, 1, n_eval))
    lam = rng.uniform(env["lambda_min"], env["lambda_max"], n_eval)
    px, py = tilt * np.cos(lam), tilt * np.sin(lam)
    ws = rng.uniform(env["spin_min"], env["spin_max"], n_eval)
    rate = rng.uniform(-rate_max, rate_max, n_eval)
    errors = []
    for cx, cy, true in ((rate, 0.0, "omega_cx"), (0.0, rate, "omega_cy")):
        tel = gw.steady_state(unit, px, py, ws, cx, cy)
        est = model.estimate(px, py, ws, tel["i_x"], tel["i_y"])
        errors.append(est[true] - rate)
    e = np.abs(np.concatenate(errors))
    return dict(index=index, name=unit.name, p95=float(np.percentile(e, 95)), max=float(e.max()), model=model)


def monte_carlo(n_units, client=None, **settings):
    """Every unit's result in index order: serially without `client`, else as one
    Dask task per unit on the client's cluster."""
    if client is None:
        return [one_unit(i, n_units, **settings) for i in range(n_units)]
    futures = client.map(one_unit, range(n_units), n_units=n_units, pure=False, **settings)
    return client.gather(futures)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--units", type=int, default=8)
    ap.add_argument("--seed", type=int, default=2017)
    ap.add_argument("--train", default=None, help="GA/ANN settings (RON); default: built-in")
    ap.add_argument("--workers", type=int, default=0, help="a LocalCluster of this many workers")
    ap.add_argument("--scheduler", default=None, help="address of a running Dask scheduler")
    a = ap.parse_args()
    client = None
    if a.scheduler or a.workers:
        from dask.distributed import Client, LocalCluster

        client = Client(a.scheduler) if a.scheduler else Client(LocalCluster(n_workers=a.workers, threads_per_worker=1))
        client.upload_file(__file__)
    for r in monte_carlo(a.units, client, seed=a.seed, train=a.train):
        print(f"{r['name']}: p95 {r['p95']:.2e} rad/s, max {r['max']:.2e} rad/s")


if __name__ == "__main__":
    main()
