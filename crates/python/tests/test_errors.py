"""Bad input raises GyroWheelError with the library's message: the file, line and
column, or the parameter; nothing is written."""

import numpy as np
import pytest

import gyrowheel as gw


def test_unit_file_syntax_error_names_line_and_column(tmp_path):
    p = tmp_path / "bad-unit.ron"
    p.write_text('(\n    name: "x",\n    design: (i_rt: oops),\n)\n')
    with pytest.raises(gw.GyroWheelError, match=r"bad-unit\.ron:3:\d+: unit file"):
        gw.load_unit(p)


def test_unit_parameter_is_named(repo):
    text = (repo / "assets/units/design.ron").read_text().replace("k_x: 0.092", "k_x: -0.092")
    with pytest.raises(gw.GyroWheelError, match=r"parameter `k_x` = -0.092: must be positive"):
        gw.Unit.parse(text, "neg.ron")


def test_missing_file_is_named(tmp_path):
    with pytest.raises(gw.GyroWheelError, match="nowhere.ron: cannot read"):
        gw.load_unit(tmp_path / "nowhere.ron")
    with pytest.raises(gw.GyroWheelError, match="nowhere.ron: cannot read the model file"):
        gw.load_model(tmp_path / "nowhere.ron")


def test_steady_state_names_row_and_parameter():
    u = gw.Unit.design_unit()
    with pytest.raises(gw.GyroWheelError, match=r"row 1: condition parameter `phi_y` = 4: .*degrees by mistake"):
        gw.steady_state(u, [0.0, 0.0], [0.0, 4.0], 150.0)
    with pytest.raises(gw.GyroWheelError, match=r"`omega_s`.*positive"):
        gw.steady_state(u, 0.0, 0.0, -1.0)
    with pytest.raises(gw.GyroWheelError, match=r"parameter `phi_y` has 3 elements, expected 2 \(or a single value\)"):
        gw.steady_state(u, [0.0, 0.0], [0.0, 0.0, 0.0], 150.0)
    with pytest.raises(gw.GyroWheelError, match=r"parameter `omega_s`: expected a number or a 1-D array"):
        gw.steady_state(u, 0.0, 0.0, np.ones((2, 2)))
    with pytest.raises(gw.GyroWheelError, match=r"parameter `params`"):
        gw.steady_state(u, 0.0, 0.0, 150.0, params="nominal")


def test_raw_file_errors_name_file_line_and_column(tmp_path):
    good = "axis,phi_x,phi_y,omega_s,table_rate,i_x,i_y\nx,0.01,0,150,-0.05,0.1,1.0\nx,0.01,0,150,0.05,0.1,-1.0\ny,0.01,0,150,-0.05,-1.0,0.2\ny,0.01,0,150,0.05,1.0,0.2\n"
    p = tmp_path / "raw.csv"
    p.write_text(good.replace(",i_y\n", ",current\n"))
    with pytest.raises(gw.GyroWheelError, match=r"raw\.csv: line 1: missing column `i_y`"):
        gw.read_raw(p)
    p.write_text(good.replace("-1.0,0.2", "nan,0.2"))
    with pytest.raises(gw.GyroWheelError, match=r"raw\.csv: line 4, column 6 `i_x`"):
        gw.fit(p)
    p.write_text(good.replace("y,0.01", "x,0.01"))
    with pytest.raises(gw.GyroWheelError, match=r"raw\.csv: line \d+: condition"):
        gw.fit(p)
    with pytest.raises(gw.GyroWheelError, match=r"<arrays>: line 3"):
        gw.RawData(["x", "q"], 0.01, 0.0, 150.0, [-0.05, 0.05], 0.1, [1.0, -1.0])


def test_model_file_errors(tmp_path, repo):
    bad = tmp_path / "bad.ron"
    bad.write_text('(format_version: 1, kind: "paper-eq28"')
    with pytest.raises(gw.GyroWheelError, match=r"bad\.ron:1:"):
        gw.load_model(bad)
    bad.write_text('(format_version: 1, kind: "quantum")')
    with pytest.raises(gw.GyroWheelError, match=r"model kind `quantum` is not supported"):
        gw.load_model(bad)


def test_training_settings_and_data_errors(tmp_path, repo):
    cfg = tmp_path / "t.ron"
    cfg.write_text("(n_hidden: 0)")
    camp = tmp_path / "c.csv"
    camp.write_text("phi_x,phi_y,omega_s,k_tx,k_ty,delta_rex\n0,0,150,1,1,0\n")
    with pytest.raises(gw.GyroWheelError, match=r"`n_hidden`"):
        gw.train(camp, settings=cfg)
    with pytest.raises(gw.GyroWheelError, match=r"c\.csv: line 1: missing column `delta_rey`"):
        gw.train(camp)
    with pytest.raises(gw.GyroWheelError, match=r"`init`"):
        gw.train(camp, init="annealing")
    cfg.write_text("(n_hidden: 4, ga: (population: ))")
    with pytest.raises(gw.GyroWheelError, match=r"t\.ron: bad settings"):
        gw.train(camp, settings=cfg)


def test_campaign_settings_errors(repo, tmp_path):
    u = gw.Unit.design_unit()
    cfg = tmp_path / "c.ron"
    cfg.write_text("(rates: Even(count: 1, max: 0.05))")
    with pytest.raises(gw.GyroWheelError, match=r"`rates.count`"):
        gw.campaign(u, "paper", settings=cfg)
    with pytest.raises(gw.GyroWheelError, match=r"parameter `method`: unknown method `fast`"):
        gw.campaign(u, "paper", method="fast")
    with pytest.raises(gw.GyroWheelError, match=r"<grid>: line 2.*`phi_x`"):
        gw.campaign(u, ([0.9], [0.0], [150.0]))


def test_save_leaves_nothing_half_written(tmp_path):
    raw, _ = gw.campaign(gw.Unit.design_unit(), ([0.02, 0.0, 0.03], [0.0, 0.02, 0.03], [140.0, 160.0, 150.0]))
    with pytest.raises(gw.GyroWheelError, match="cannot write"):
        raw.write(tmp_path / "no-such-dir" / "deeper" / "raw.csv")
    assert not (tmp_path / "no-such-dir" / "deeper" / "raw.csv").exists()


def test_coefficients_only_for_the_paper_kind(tmp_path, repo):
    raw, _ = gw.campaign(gw.load_unit(repo / "assets/units/design.ron"), "disc", settings=repo / "assets/campaign-coupled.ron")
    m = gw.calibrate(raw)
    with pytest.raises(gw.GyroWheelError, match="paper-eq28"):
        m.coefficients(0.0, 0.0, 150.0)
    assert m.metrics() == {}
    assert m.seed is None


def test_writes_never_replace_a_users_file(tmp_path):
    """A file the tool did not write (no provenance sidecar) is refused and kept; a
    file it wrote (with its sidecar) may be replaced."""
    raw, fits = gw.campaign(gw.Unit.design_unit(), ([0.02, 0.0], [0.0, 0.02], [140.0, 160.0]))
    mine = tmp_path / "notes.csv"
    mine.write_text("my own notes\n")
    for write in (raw.write, fits.write):
        with pytest.raises(gw.GyroWheelError, match="did not write it"):
            write(mine)
        assert mine.read_text() == "my own notes\n"
    out = tmp_path / "raw.csv"
    raw.write(out)
    assert (tmp_path / "raw.csv.meta.json").exists()
    raw.write(out)  # its own file, with its sidecar: replaced
    with pytest.raises(gw.GyroWheelError, match="folder"):
        raw.write(tmp_path)
