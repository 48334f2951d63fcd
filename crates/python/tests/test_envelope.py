"""The one envelope rule from Python (docs/robustness.md, "One envelope rule"): the
same rates and flags as `cargo xtask estimate` for the same hostile rows, NaN always
flagged, absurd rows never computed into absurd rates; the command line's limits;
TypeError for what is not a real number; conditions outside the unit's envelope
refused."""

import math

import numpy as np
import pytest

import gyrowheel as gw

NOT_COMPUTED = gw.ENVELOPE_NON_FINITE | gw.ENVELOPE_RANGE

# rows the command line parses: (phi_x, phi_y, omega_s, i_x, i_y)
PARSED = [
    (0.01, 0.02, 157.08, 1e-3, -2e-3),
    (0.01, 0.02, 0.0, 1e-3, -2e-3),
    (0.01, 0.02, 1e-300, 1e-3, -2e-3),
    (0.01, 0.02, -157.08, 1e-3, -2e-3),
    (0.01, 0.02, 157.08, 1e100, -2e-3),
    (0.5, 0.0, 157.08, 1e-3, -2e-3),
    (0.0, 0.0, 180.64, -4e-3, 4e-3),
]


def fixture(repo, name):
    return repo / "crates/estimator/benches/data" / name


def columns(rows):
    return [np.array([r[k] for r in rows]) for k in range(5)]


@pytest.mark.parametrize("name", ["model.ron", "coupled.ron"])
def test_estimate_agrees_with_the_command_line_on_hostile_rows(repo, run_xtask, tmp_path, name):
    model = gw.load_model(fixture(repo, name))
    rate_max = max(abs(model.envelope["spin_max"]), 1.0)
    tel = tmp_path / "t.csv"
    tel.write_text(
        "phi_x,phi_y,omega_s,i_x,i_y\n"
        + "".join(",".join(repr(v) for v in r) + "\n" for r in PARSED)
    )
    out = tmp_path / "o.csv"
    run_xtask("estimate", "--model", fixture(repo, name), "--input", tel, "--output", out)
    lines = out.read_text().splitlines()[1:]
    e = model.estimate(*columns(PARSED))
    for k, line in enumerate(lines):
        cx, cy, inside = line.split(",")[-3:]
        cx, cy = float(cx), float(cy)
        # the same bits (NaN as NaN), the same in_envelope
        for got, want in [(cx, e["omega_cx"][k]), (cy, e["omega_cy"][k])]:
            assert (math.isnan(got) and math.isnan(want)) or got == want, (k, got, want)
        assert (inside == "true") == bool(e["in_envelope"][k]), k
        # NaN exactly when flagged, never a rate beyond the rotor's
        nan = math.isnan(e["omega_cx"][k])
        assert nan == bool(e["flags"][k] & NOT_COMPUTED), (k, e["flags"][k])
        if not nan:
            assert abs(e["omega_cx"][k]) <= rate_max and abs(e["omega_cy"][k]) <= rate_max
    assert e["in_envelope"][0]
    assert math.isnan(e["omega_cx"][4])  # 1e100 A


def test_nan_and_absurd_values_are_flagged(repo):
    model = gw.load_model(fixture(repo, "model.ron"))
    base = (0.01, 0.02, 157.08, 1e-3, -2e-3)
    for k, v, flag in [
        (3, float("nan"), gw.ENVELOPE_NON_FINITE),
        (2, float("nan"), gw.ENVELOPE_NON_FINITE),
        (0, float("inf"), gw.ENVELOPE_NON_FINITE),
        (3, 1e308, gw.ENVELOPE_RANGE),
        (4, -1e308, gw.ENVELOPE_RANGE),
        (2, 1e-300, gw.ENVELOPE_RANGE),
    ]:
        row = list(base)
        row[k] = v
        e = model.estimate(*row)
        assert math.isnan(e["omega_cx"][0]) and math.isnan(e["omega_cy"][0]), (k, v)
        assert e["flags"][0] & flag, (k, v, e["flags"][0])
        assert not e["in_envelope"][0]


def test_arrays_that_are_not_real_numbers_raise_type_error(repo):
    model = gw.load_model(fixture(repo, "model.ron"))
    u = gw.Unit.design_unit()
    good = [0.01, 0.02, 157.08, 1e-3, -2e-3]
    for bad in [
        None,
        "0.01",
        np.array(["0.01"]),
        np.array([0.01 + 1e-3j]),
        0.01 + 0j,
        np.array([0.01, None], dtype=object),
        [0.01, None],
        True,
    ]:
        args = list(good)
        args[0] = bad
        with pytest.raises(TypeError, match="parameter `phi_x`"):
            model.estimate(*args)
        with pytest.raises(TypeError, match="parameter `phi_x`"):
            gw.steady_state(u, bad, 0.0, 157.08)
    # integers are real numbers
    e = model.estimate(0, 0, 157, 0, 0)
    assert e["omega_cx"].dtype == np.float64


def test_command_line_limits_and_the_unit_envelope():
    u = gw.Unit.design_unit()
    with pytest.raises(gw.GyroWheelError, match="`points` = 1000000000: must be between 1 and 65536"):
        gw.steady_state(u, 0.0, 0.0, 157.08, points=10**9)
    with pytest.raises(gw.GyroWheelError, match="points"):
        gw.steady_state(u, 0.0, 0.0, 157.08, points=0)
    r = gw.steady_state(u, 0.0, 0.0, 157.08, points=gw.MAX_STEADY_POINTS)
    assert np.isfinite(r["i_x"]).all()
    # outside the unit's envelope: refused, as `cargo xtask steady`
    with pytest.raises(gw.GyroWheelError, match=r"row 1: .*envelope"):
        gw.steady_state(u, [0.0, 0.09], 0.0, 157.08)
    with pytest.raises(gw.GyroWheelError, match="envelope"):
        gw.steady_state(u, 0.0, 0.0, 400.0)
    with pytest.raises(gw.GyroWheelError, match="envelope"):
        gw.campaign(u, grid=(np.array([0.09]), np.array([0.0]), np.array([157.08])))


def test_ctrl_c_interrupts_a_campaign(ctrl_c):
    """A SIGINT during a closed-loop campaign raises KeyboardInterrupt from the call
    (the campaign is told to stop before its next condition: the library's test
    `cancelled_campaign_stops_before_the_next_condition`)."""
    import signal
    import threading

    u = gw.Unit.design_unit()
    timer = threading.Timer(0.5, lambda: signal.raise_signal(signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            gw.campaign(u, grid="disc", method="closed-loop")
    finally:
        timer.cancel()
