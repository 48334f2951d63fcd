"""The Python package against the Rust commands on the same files: the same numbers,
bit for bit, since both run the same library code."""

import csv
from pathlib import Path

import numpy as np
import pytest

import gyrowheel as gw

DESIGN = "assets/units/design.ron"
UNIT_A = "assets/units/unit-a.ron"

# Reduced GA/ANN settings so that training takes a second, not a minute.
SMALL_TRAIN = """(
    n_hidden: 4,
    ga: (population: 12, generations: 3),
    trainbr: (epochs: 40),
)
"""


def read_csv(path):
    """Columns of a CSV file as lists of strings (Python's own parser)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    return {h: [r[i] for r in body] for i, h in enumerate(header)}


def floats(col):
    return np.array([float(x) for x in col], dtype=np.float64)


def assert_bits(a, b, what):
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    assert a.shape == b.shape, what
    same = a.view(np.uint64) == b.view(np.uint64)
    assert same.all(), f"{what}: {np.count_nonzero(~same)} of {a.size} differ, e.g. {a[~same][:3]} vs {b[~same][:3]}"


def write_conditions(path, phi_x, phi_y, omega_s, omega_cx, omega_cy):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["phi_x", "phi_y", "omega_s", "omega_cx", "omega_cy"])
        for row in zip(phi_x, phi_y, omega_s, omega_cx, omega_cy):
            w.writerow([repr(float(v)) for v in row])


@pytest.fixture(scope="module")
def conditions():
    rng = np.random.default_rng(20170)
    n = 200
    tilt = np.deg2rad(4.0) * np.sqrt(rng.uniform(0, 1, n))
    lam = rng.uniform(0, 2 * np.pi, n)
    return dict(
        phi_x=tilt * np.cos(lam),
        phi_y=tilt * np.sin(lam),
        omega_s=rng.uniform(133.52, 180.64, n),
        omega_cx=rng.uniform(-0.05, 0.05, n),
        omega_cy=rng.uniform(-0.05, 0.05, n),
    )


@pytest.mark.parametrize("unit_file", [DESIGN, UNIT_A])
def test_steady_state_matches_xtask_steady(repo, run_xtask, scratch, conditions, unit_file):
    inp = scratch / f"cond-{Path(unit_file).stem}.csv"
    out = scratch / f"steady-{Path(unit_file).stem}.csv"
    write_conditions(inp, **conditions)
    run_xtask("steady", "--unit", unit_file, "--input", inp, "--output", out)
    rust = read_csv(out)
    py = gw.steady_state(gw.load_unit(repo / unit_file), **conditions)
    for k in ("i_x", "i_y", "t_m"):
        assert_bits(py[k], floats(rust[k]), k)
    # the rates matter: without them the currents change
    still = gw.steady_state(gw.load_unit(repo / unit_file), conditions["phi_x"], conditions["phi_y"], conditions["omega_s"])
    assert np.all(still["i_y"] != py["i_y"])


def test_unit_properties(repo):
    u = gw.load_unit(repo / UNIT_A)
    assert u.name == "unit-a"
    assert u.deviation["i_gt"] == 0.08 and u.deviation["i_mt"] == 0.0
    assert u.truth["i_gt"] == u.design["i_gt"] * (1 + 0.08)
    assert u.envelope["tilt_max"] == np.deg2rad(4.0)
    assert gw.Unit.parse(u.to_ron(), "again") == u
    assert gw.Unit.design_unit() == gw.load_unit(repo / DESIGN)


@pytest.fixture(scope="module")
def paper_campaign(run_xtask, scratch):
    out = scratch / "campaign-paper"
    run_xtask("campaign", "--unit", DESIGN, "--grid", "paper", "--out", out)
    return out


def test_campaign_matches_xtask_campaign(repo, paper_campaign):
    raw, fits = gw.campaign(gw.load_unit(repo / DESIGN), "paper")
    assert len(raw) == 287 * 2 * 11 and len(fits) == 287
    assert raw.to_csv() == (paper_campaign / "rate_table_raw.csv").read_text()
    assert fits.to_csv() == (paper_campaign / "campaign.csv").read_text()
    rust = read_csv(paper_campaign / "campaign.csv")
    d = fits.to_dict()
    for k in ("k_tx", "k_ty", "delta_rex", "delta_rey", "rms_x"):
        assert_bits(d[k], floats(rust[k]), k)


def test_closed_loop_campaign_matches_xtask(repo, run_xtask, scratch):
    grid = scratch / "grid2.csv"
    grid.write_text("phi_x,phi_y,omega_s\n0.02,0.01,157.08\n0.0,-0.03,140.0\n")
    out = scratch / "campaign-cl"
    run_xtask("campaign", "--unit", UNIT_A, "--grid", grid, "--method", "closed-loop", "--seed", 5, "--out", out)
    px, py_, ws = np.array([0.02, 0.0]), np.array([0.01, -0.03]), np.array([157.08, 140.0])
    raw, fits = gw.campaign(gw.load_unit(repo / UNIT_A), (px, py_, ws), method="closed-loop", seed=5)
    assert raw.to_csv() == (out / "rate_table_raw.csv").read_text()
    assert fits.to_csv() == (out / "campaign.csv").read_text()
    # from a file, the same grid
    raw2, _ = gw.campaign(gw.load_unit(repo / UNIT_A), str(grid), method="closed-loop", seed=5)
    assert raw2.to_csv() == raw.to_csv()


def test_fit_of_lab_style_file_matches_xtask_fit(repo, run_xtask, scratch, paper_campaign):
    """A lab's file: columns in another order, an extra column, noisy currents."""
    sim = read_csv(paper_campaign / "rate_table_raw.csv")
    rng = np.random.default_rng(7)
    n = len(sim["axis"])
    lab = scratch / "lab_raw.csv"
    with open(lab, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["operator", "i_y", "i_x", "table_rate", "omega_s", "phi_y", "phi_x", "axis"])
        for r in range(n):
            ix = float(sim["i_x"][r]) + rng.normal(0, 1e-6)
            iy = float(sim["i_y"][r]) + rng.normal(0, 1e-6)
            w.writerow(["ab", repr(iy), repr(ix), sim["table_rate"][r], sim["omega_s"][r], sim["phi_y"][r], sim["phi_x"][r], sim["axis"][r]])
    out = scratch / "lab_campaign.csv"
    run_xtask("fit", "--raw", lab, "--output", out)
    fits = gw.fit(lab)
    assert fits.to_csv() == out.read_text()
    raw = gw.read_raw(lab)
    assert raw.fit().to_csv() == out.read_text()
    # the same rows given as arrays fit the same
    d = raw.to_dict()
    again = gw.RawData(d["axis"], d["phi_x"], d["phi_y"], d["omega_s"], d["table_rate"], d["i_x"], d["i_y"])
    assert again.fit().to_csv() == out.read_text()
    rust = read_csv(out)
    assert_bits(fits.to_dict()["k_ty"], floats(rust["k_ty"]), "k_ty")


@pytest.fixture(scope="module")
def trained(run_xtask, scratch, paper_campaign):
    cfg = scratch / "small-train.ron"
    cfg.write_text(SMALL_TRAIN)
    data = str(paper_campaign / "campaign.csv")
    out = scratch / "model.ron"
    run_xtask("train", "--data", data, "--config", cfg, "--output", out, "--seed", 11)
    return dict(config=cfg, data=data, model=out)


def test_train_matches_xtask_train_bit_for_bit(trained):
    m = gw.train(trained["data"], settings=trained["config"], seed=11)
    assert m.kind == "paper-eq28" and m.seed == 11
    # the command's file with its accuracy estimate, byte for byte
    assert m.to_ron() == Path(trained["model"]).read_text() and m.accuracy is not None
    assert m.settings["n_hidden"] == 4 and m.settings["ga"]["population"] > 0
    assert set(m.metrics()) == {"delta_rex", "delta_rey", "k_tx", "k_ty"}
    # another seed, another model
    assert gw.train(trained["data"], settings=trained["config"], seed=12).to_ron() != m.to_ron()


def test_model_file_round_trip(trained, scratch):
    m = gw.load_model(trained["model"])
    copy = scratch / "copy.ron"
    m.save(copy)
    assert copy.read_text() == Path(trained["model"]).read_text()
    assert gw.Model.parse(copy.read_text()).to_ron() == m.to_ron()


def telemetry(unit, n, seed):
    """Telemetry from the steady state at random rates, with rows outside the
    envelope (tilt 5°, spin 100 rad/s) appended."""
    rng = np.random.default_rng(seed)
    tilt = np.deg2rad(4.0) * np.sqrt(rng.uniform(0, 1, n))
    lam = rng.uniform(0, np.pi / 2, n)
    px, py_ = tilt * np.cos(lam), tilt * np.sin(lam)
    ws = rng.uniform(133.52, 180.64, n)
    cx, cy = rng.uniform(-0.05, 0.05, n), np.zeros(n)
    s = gw.steady_state(unit, px, py_, ws, cx, cy)
    # two rows outside the envelope (the steady state refuses to simulate there, so
    # they carry the currents of the first row: the estimators flag them either way)
    px = np.append(px, [np.deg2rad(5.0), 0.01])
    py_ = np.append(py_, [0.0, 0.01])
    ws = np.append(ws, [150.0, 100.0])
    cx = np.append(cx, [0.0, 0.0])
    i_x = np.append(s["i_x"], [s["i_x"][0]] * 2)
    i_y = np.append(s["i_y"], [s["i_y"][0]] * 2)
    return dict(phi_x=px, phi_y=py_, omega_s=ws, i_x=i_x, i_y=i_y), cx


def write_telemetry(path, tel):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["phi_x", "phi_y", "omega_s", "i_x", "i_y"])
        for row in zip(*(tel[k] for k in ("phi_x", "phi_y", "omega_s", "i_x", "i_y"))):
            w.writerow([repr(float(v)) for v in row])


def test_estimate_paper_model_matches_xtask_estimate(repo, run_xtask, scratch, trained):
    tel, true_cx = telemetry(gw.load_unit(repo / DESIGN), 300, 3)
    inp, out = scratch / "tel.csv", scratch / "est.csv"
    write_telemetry(inp, tel)
    run_xtask("estimate", "--model", trained["model"], "--input", inp, "--output", out)
    rust = read_csv(out)
    est = gw.load_model(trained["model"]).estimate(**tel)
    assert_bits(est["omega_cx"], floats(rust["omega_cx"]), "omega_cx")
    assert_bits(est["omega_cy"], floats(rust["omega_cy"]), "omega_cy")
    assert [str(b).lower() for b in est["in_envelope"]] == rust["in_envelope"]
    assert not est["in_envelope"][-2] and est["flags"][-2] & gw.ENVELOPE_TILT
    assert not est["in_envelope"][-1] and est["flags"][-1] & gw.ENVELOPE_SPIN
    assert est["in_envelope"][:-2].all()
    # a small network still senses the rate: the error is far below the ±0.05 rad/s range
    assert np.max(np.abs(est["omega_cx"][:-2] - true_cx[:-2])) < 5e-3


def test_calibrate_and_coupled_estimate_match_xtask(repo, run_xtask, scratch):
    out = scratch / "campaign-coupled"
    run_xtask("campaign", "--unit", UNIT_A, "--grid", "disc", "--config", "assets/campaign-coupled.ron", "--out", out)
    raw_path = str(out / "rate_table_raw.csv")
    model_path = scratch / "coupled.ron"
    run_xtask("calibrate", "--raw", raw_path, "--output", model_path)
    py_model = gw.calibrate(raw_path)
    rust_model = gw.load_model(model_path)
    assert py_model.kind == rust_model.kind == "coupled-second-order"

    def body(text, skip=("producer",)):
        return [l for l in text.splitlines() if not any(f"{k}:" in l for k in skip)]

    assert body(py_model.to_ron()) == body(model_path.read_text())
    # the library's calibration, the same one `cargo xtask calibrate` runs
    assert py_model.producer.startswith("gyrowheel calibrate")
    # Python's own campaign, same settings, calibrates the same
    raw, _ = gw.campaign(gw.load_unit(repo / UNIT_A), "disc", settings=repo / "assets/campaign-coupled.ron")
    assert raw.to_csv() == (out / "rate_table_raw.csv").read_text()
    skip = ("producer", "data")
    assert body(gw.calibrate(raw).to_ron(), skip) == body(model_path.read_text(), skip)

    tel, true_cx = telemetry(gw.load_unit(repo / UNIT_A), 200, 4)
    inp, est_out = scratch / "tel-coupled.csv", scratch / "est-coupled.csv"
    write_telemetry(inp, tel)
    run_xtask("estimate", "--model", model_path, "--input", inp, "--output", est_out)
    rust = read_csv(est_out)
    est = py_model.estimate(**tel)
    assert_bits(est["omega_cx"], floats(rust["omega_cx"]), "omega_cx")
    assert_bits(est["omega_cy"], floats(rust["omega_cy"]), "omega_cy")
    assert [str(b).lower() for b in est["in_envelope"]] == rust["in_envelope"]
    inside = est["in_envelope"]
    assert np.max(np.abs(est["omega_cx"][inside] - true_cx[inside])) < 1e-9


def test_train_with_the_paper_settings_matches_xtask(run_xtask, scratch, paper_campaign):
    """assets/train.ron: the paper's Tables 3–4 (population 100, 50 generations,
    2000 epochs), the default of the command."""
    data = str(paper_campaign / "campaign.csv")
    out = scratch / "model-paper.ron"
    run_xtask(
        "train", "--data", data, "--config", "assets/train.ron", "--output", out, "--no-accuracy"
    )
    m = gw.train(data, settings="assets/train.ron", accuracy=False)
    assert m.seed == 2017
    assert m.to_ron() == out.read_text()


def test_fit_of_eq20_by_numpy_least_squares(paper_campaign):
    """A second way to the fit of Eq. (20): numpy's least squares per condition."""
    raw = gw.read_raw(paper_campaign / "rate_table_raw.csv").to_dict()
    fits = gw.fit(paper_campaign / "rate_table_raw.csv").to_dict()
    axis = np.array(raw["axis"])
    for k in range(287):
        at = (raw["phi_x"] == fits["phi_x"][k]) & (raw["phi_y"] == fits["phi_y"][k]) & (raw["omega_s"] == fits["omega_s"][k])
        x, y = at & (axis == "x"), at & (axis == "y")
        # x_c on the table: w = k_ty (−i_y) − δ_rex; y_c: w = k_tx i_x − δ_rey
        (k_ty, c_x), *_ = np.linalg.lstsq(np.c_[-raw["i_y"][x], np.ones(x.sum())], raw["table_rate"][x], rcond=None)
        (k_tx, c_y), *_ = np.linalg.lstsq(np.c_[raw["i_x"][y], np.ones(y.sum())], raw["table_rate"][y], rcond=None)
        np.testing.assert_allclose([k_ty, k_tx], [fits["k_ty"][k], fits["k_tx"][k]], rtol=1e-13)
        # δ to a few ulp of the table rates (0.05 rad/s: ulp 6.9e-18); δ → 0 at zero tilt
        np.testing.assert_allclose([-c_x, -c_y], [fits["delta_rex"][k], fits["delta_rey"][k]], rtol=0, atol=1e-16)
