"""What analysts lean on: train() with the accuracy estimate (the command's file),
progress and Ctrl-C in long calls, pickled models across processes, pandas tables in
and out (optional), and the Monte Carlo example on a Dask LocalCluster."""

import _thread
import multiprocessing
import pickle
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import gyrowheel as gw

from test_against_xtask import DESIGN, SMALL_TRAIN, UNIT_A, assert_bits

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "montecarlo_dask.py"


@pytest.fixture(scope="module")
def small(scratch, run_xtask):
    cfg = scratch / "analyst-train.ron"
    cfg.write_text(SMALL_TRAIN)
    out = scratch / "analyst-campaign"
    run_xtask("campaign", "--unit", DESIGN, "--grid", "paper", "--out", out)
    return dict(config=cfg, data=str(out / "campaign.csv"))


def test_train_with_accuracy_is_the_commands_file(small, scratch, run_xtask):
    out = scratch / "model-accuracy.ron"
    run_xtask("train", "--data", small["data"], "--config", small["config"], "--output", out, "--seed", 3)
    m = gw.train(small["data"], settings=small["config"], seed=3)
    assert m.to_ron() == out.read_text()
    assert m.accuracy is not None and m.accuracy["max"] > 0 and m.accuracy["folds"]
    assert "accuracy:" in m.to_ron()
    # as --no-accuracy
    bare = scratch / "model-bare.ron"
    run_xtask("train", "--data", small["data"], "--config", small["config"], "--output", bare, "--seed", 3, "--no-accuracy")
    n = gw.train(small["data"], settings=small["config"], seed=3, accuracy=False)
    assert n.to_ron() == bare.read_text() and n.accuracy is None
    # pickled, the same model
    assert pickle.loads(pickle.dumps(m)).to_ron() == m.to_ron()


def test_train_require(small):
    with pytest.raises(gw.GyroWheelError, match="required accuracy not met") as e:
        gw.train(small["data"], settings=small["config"], seed=3, require=1e-12)
    assert e.value.model.accuracy["max"] > 1e-12
    with pytest.raises(gw.GyroWheelError, match="needs the estimate"):
        gw.train(small["data"], settings=small["config"], accuracy=False, require=1.0)


def test_progress_callback_and_its_exception(small, repo):
    seen = []
    gw.train(small["data"], settings=small["config"], seed=3, progress=lambda *a: seen.append(a))
    stages = [s for s, _, _ in seen]
    assert stages[0] == "train" and stages[-1] == "accuracy"
    train = [(d, t) for s, d, t in seen if s == "train"]
    assert [d for d, _ in train] == sorted(d for d, _ in train) and train[-1][0] == train[-1][1] > 0
    assert seen[-1][1] == seen[-1][2]
    camp = []
    gw.campaign(gw.load_unit(repo / UNIT_A), "paper", progress=lambda *a: camp.append(a))
    assert camp[-1] == ("campaign", 287, 287)
    assert all(s == "campaign" and 0 < d <= t == 287 for s, d, t in camp)

    class Stop(Exception):
        pass

    def stop(*_):
        raise Stop()

    with pytest.raises(Stop):
        gw.campaign(gw.load_unit(repo / UNIT_A), "disc", progress=stop)
    with pytest.raises(gw.GyroWheelError, match="progress"):
        gw.campaign(gw.load_unit(repo / UNIT_A), "paper", progress=3)


def test_progress_with_tqdm(small, capsys):
    pytest.importorskip("tqdm")
    gw.train(small["data"], settings=small["config"], seed=3, accuracy=False, progress=True)
    assert "train" in capsys.readouterr().err


def test_ctrl_c_interrupts_train_and_campaign(small, repo, ctrl_c):
    slow = SMALL_TRAIN.replace("epochs: 40", "epochs: 100000").replace("generations: 3", "generations: 1000")
    cfg = Path(small["config"]).with_name("slow-train.ron")
    cfg.write_text(slow)
    for call in (
        lambda: gw.train(small["data"], settings=cfg, seed=3),
        lambda: gw.campaign(gw.load_unit(repo / UNIT_A), "disc", method="closed-loop"),
    ):
        t = threading.Timer(0.5, _thread.interrupt_main)
        t.start()
        with pytest.raises(KeyboardInterrupt):
            call()
        t.join()
    # the module keeps working
    assert gw.train(small["data"], settings=small["config"], seed=3, accuracy=False).kind == "paper-eq28"


def _estimate(args):
    model, tel = args
    return model.estimate(**tel)


def test_models_pickle_across_processes(small, repo, scratch, run_xtask):
    paper = gw.train(small["data"], settings=small["config"], seed=3, accuracy=False)
    out = scratch / "analyst-coupled"
    run_xtask("campaign", "--unit", UNIT_A, "--grid", "disc", "--config", "assets/campaign-coupled.ron", "--out", out)
    coupled = gw.calibrate(str(out / "rate_table_raw.csv"))
    rng = np.random.default_rng(1)
    n = 50
    tilt = np.deg2rad(3.5) * np.sqrt(rng.uniform(0, 1, n))
    lam = rng.uniform(0, 2 * np.pi, n)
    px, py, ws = tilt * np.cos(lam), tilt * np.sin(lam), rng.uniform(140, 175, n)
    s = gw.steady_state(gw.load_unit(repo / UNIT_A), px, py, ws, rng.uniform(-0.05, 0.05, n))
    tel = dict(phi_x=px, phi_y=py, omega_s=ws, i_x=s["i_x"], i_y=s["i_y"])
    for m in (paper, coupled):
        copy = pickle.loads(pickle.dumps(m))
        assert copy.to_ron() == m.to_ron() and copy.kind == m.kind and copy.data == m.data
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        results = pool.map(_estimate, [(paper, tel), (coupled, tel)])
    for m, r in zip((paper, coupled), results):
        here = m.estimate(**tel)
        assert_bits(r["omega_cx"], here["omega_cx"], f"{m.kind} omega_cx")
        assert_bits(r["omega_cy"], here["omega_cy"], f"{m.kind} omega_cy")


def test_pandas_in_and_out(small, repo):
    pd = pytest.importorskip("pandas")
    unit = gw.load_unit(repo / UNIT_A)
    cond = pd.DataFrame(
        dict(phi_x=[0.0, 0.02, -0.01], phi_y=[0.0, 0.01, 0.03], omega_s=[157.08, 140.0, 170.0], omega_cx=[0.01, -0.02, 0.0]),
        index=["a", "b", "c"],
    )
    s = gw.steady_state(unit, cond)
    assert isinstance(s, pd.DataFrame) and list(s.index) == ["a", "b", "c"] and list(s.columns) == ["i_x", "i_y", "t_m"]
    d = gw.steady_state(unit, cond["phi_x"], cond["phi_y"], cond["omega_s"], cond["omega_cx"])
    assert_bits(s["i_y"].to_numpy(), d["i_y"], "i_y")
    # a dict of arrays works the same (a dict back)
    assert_bits(gw.steady_state(unit, {k: cond[k].to_numpy() for k in cond})["i_y"], d["i_y"], "i_y")
    model = gw.train(small["data"], settings=small["config"], seed=3, accuracy=False)
    tel = cond[["phi_x", "phi_y", "omega_s"]].assign(i_x=s["i_x"], i_y=s["i_y"])
    e = model.estimate(tel)
    assert isinstance(e, pd.DataFrame) and list(e.index) == ["a", "b", "c"]
    assert_bits(e["omega_cx"].to_numpy(), model.estimate(**{k: tel[k] for k in tel})["omega_cx"], "omega_cx")
    # tables of the files' columns, in and out
    raw, fits = gw.campaign(unit, "paper")
    assert isinstance(raw.to_frame(), pd.DataFrame) and len(fits.to_frame()) == 287
    assert gw.fit(raw.to_frame()).to_csv() == fits.to_csv()
    assert gw.train(fits.to_frame(), settings=small["config"], seed=3, accuracy=False).to_ron().replace(
        "<DataFrame>", "<campaign>"
    ) == gw.train(fits, settings=small["config"], seed=3, accuracy=False).to_ron()
    grid = pd.DataFrame(dict(phi_x=[0.0, 0.02], phi_y=[0.0, 0.0], omega_s=[157.08, 140.0]))
    assert gw.campaign(unit, grid)[1].to_csv() == gw.campaign(unit, (grid.phi_x, grid.phi_y, grid.omega_s))[1].to_csv()
    with pytest.raises(gw.GyroWheelError, match="no column `i_y`"):
        model.estimate(tel.drop(columns="i_y"))
    with pytest.raises(gw.GyroWheelError, match="leave the other column parameters out"):
        model.estimate(tel, tel["phi_y"])


def test_works_without_pandas(repo):
    code = (
        "import sys; sys.modules['pandas'] = None\n"
        "import gyrowheel as gw\n"
        f"u = gw.load_unit({str(repo / UNIT_A)!r})\n"
        "d = gw.steady_state(u, dict(phi_x=[0.0], phi_y=[0.0], omega_s=[157.08]))\n"
        "assert isinstance(d, dict)\n"
        "raw, fits = gw.campaign(u, (0.0, 0.0, 157.08))\n"
        "try:\n    fits.to_frame()\nexcept ImportError as e:\n    assert 'pandas' in str(e)\nelse:\n    raise AssertionError\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def load_example():
    sys.path.insert(0, str(EXAMPLE.parent))
    try:
        import montecarlo_dask
    finally:
        sys.path.remove(str(EXAMPLE.parent))
    return montecarlo_dask


def test_monte_carlo_on_dask_is_the_serial_run(small):
    distributed = pytest.importorskip("dask.distributed")
    mc = load_example()
    settings = dict(seed=5, train=str(small["config"]), n_eval=20)
    serial = mc.monte_carlo(3, **settings)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        with distributed.Client(cluster) as client:
            # the workers import the example as a cluster's would: sent to them
            client.upload_file(str(EXAMPLE))
            dist = mc.monte_carlo(3, client, **settings)
    assert [r["name"] for r in dist] == ["mc-001", "mc-002", "mc-003"]
    for a, b in zip(serial, dist):
        assert a["model"].to_ron() == b["model"].to_ron()
        assert_bits([a["p95"], a["max"]], [b["p95"], b["max"]], a["name"])
    # units differ, and the networks sense the rate
    assert len({r["model"].to_ron() for r in serial}) == 3
    assert all(r["max"] < 5e-3 for r in serial)
