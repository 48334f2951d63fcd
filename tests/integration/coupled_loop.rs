//! The coupled estimator calibrated from a closed-loop campaign and tested on
//! independent closed-loop telemetry (gyrowheel-studies' coupled_loop), on a reduced
//! configuration: the design unit, a coarse disc grid (φ ∈ {0, 2, 4}°, 8 directions,
//! 2 spin rates, 3 table rates per axis), surfaces of degree 3/1 without κ̂, 16 evaluation runs
//! under the noise preset, a short slew.
use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::coupled::SurfaceSettings;
use gyrowheel_ratetable::TableRates;
use gyrowheel_studies::coupled_loop::{study, CoupledLoopSettings, DiscGrid, StudyUnit};
use gyrowheel_studies::dynamic::SlewSettings;

fn reduced(seed: u64) -> CoupledLoopSettings {
    CoupledLoopSettings {
        rates: TableRates::Even {
            count: 3,
            max: 0.05,
        },
        grid: DiscGrid {
            tilts_deg: vec![0.0, 2.0, 4.0],
            directions: 8,
            spin_rates: vec![133.52, 180.64],
        },
        // Without κ̂ (identified by a nonlinear search on the surface residual, which
        // the loop's irregular share moves: see docs/coupled.md), the surfaces are a
        // linear fit of the data, the same for both calibrations.
        surfaces: SurfaceSettings {
            deg_xy: 3,
            deg_z: 1,
            kappa_scaling: false,
        },
        n_eval: 16,
        slew: SlewSettings {
            rest: 0.2,
            acceleration: (0.008, -0.006),
            accelerate: 1.0,
            coast: 0.2,
            after: 0.1,
        },
        ramp_periods: 40,
        ramp_average_periods: 20,
        networks: false,
        seed,
        ..CoupledLoopSettings::default()
    }
}

#[test]
fn coupled_loop_reads_at_the_floor_and_measures_the_rate_derivative_term() {
    let unit = Unit::design();
    let s = reduced(2017);
    let su = [StudyUnit {
        unit: &unit,
        networks: None,
    }];
    let st = study(&s, &su, &gyrowheel_studies::Silent).unwrap();
    let u = &st.units[0];
    let row = |name: &str| {
        u.estimators
            .iter()
            .find(|e| e.name.starts_with(name))
            .unwrap_or_else(|| panic!("{name} in {:?}", u.estimators))
    };
    let exact = row("exact inverse");
    let ideal = row("coupled, ideal loop");
    // (1) Without noise, what the closed loop adds to the ideal loop (the exact
    // inverse of the ideal map on noise-free closed-loop telemetry: RK4 and the
    // harmonics the resonators do not hold) is below 1 % of the current-noise floor,
    // and the closed-loop-calibrated estimator's own excess under noise (against the
    // exact inverse on the same runs) stays far below the floor even with these coarse
    // surfaces' model error removed from the comparison: the steady- and the
    // closed-loop-calibrated estimators of the same grid differ by less than 5 % of it.
    let steady = row("coupled, steady");
    let cl = row("coupled, closed-loop");
    assert!(u.loop_share_rms > 0.0 && u.loop_share_rms < 0.01 * u.floor);
    assert!(
        (u.loop_share_after_rms - u.loop_share_rms).abs() < 0.05 * u.floor,
        "loop share {:.3e} -> {:.3e}",
        u.loop_share_rms,
        u.loop_share_after_rms
    );
    assert!((steady.noise_free_rms - cl.noise_free_rms).abs() < 0.05 * u.floor);
    // (2) Paired against the floor on the same noisy runs: the exact inverse's RMS is
    // the floor within its sampling (the 95 % interval of 32 errors, ±35 %) and the
    // tilt and spin sensors' ~10 % share; the ideal-loop-calibrated coupled estimator
    // adds less than 5 % of the floor to it.
    assert!(
        exact.ratio_low < 1.15 && exact.ratio_high > 0.95,
        "exact inverse {:.3} ({:.3}–{:.3})",
        exact.ratio,
        exact.ratio_low,
        exact.ratio_high
    );
    assert!(
        ideal.excess_rms < 0.05 * u.floor,
        "ideal-loop coupled excess {:.3e} against the floor {:.3e}",
        ideal.excess_rms,
        u.floor
    );
    assert!((ideal.ratio - exact.ratio).abs() < 0.05);
    // (3) The ω̇_c term: the diagonal is the inertia torque J/k_c within 10 %, and as a
    // rate error the off-diagonal is κ = J/H within 10 % (docs/gyro.md measured
    // 3.6e-3 s against 3.44e-3 s).
    let sl = st.slew.as_ref().unwrap();
    let t = &sl.term;
    for k in 0..2 {
        assert!(
            (t.d[k][k] / t.inertia_only - 1.0).abs() < 0.1,
            "D = {:?} against J/k_c = {}",
            t.d,
            t.inertia_only
        );
        assert!(
            (t.rate_equivalent[k][1 - k].abs() / t.kappa - 1.0).abs() < 0.1,
            "A⁻¹D = {:?} against κ = {}",
            t.rate_equivalent,
            t.kappa
        );
    }
}

#[test]
fn coupled_loop_is_deterministic_at_any_thread_count() {
    let unit = Unit::design();
    let tiny = |seed| CoupledLoopSettings {
        grid: DiscGrid {
            tilts_deg: vec![0.0, 4.0],
            directions: 4,
            spin_rates: vec![133.52, 180.64],
        },
        surfaces: SurfaceSettings {
            deg_xy: 1,
            deg_z: 1,
            kappa_scaling: false,
        },
        n_eval: 3,
        ..reduced(seed)
    };
    let at = |threads: usize, seed: u64| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let su = [StudyUnit {
            unit: &unit,
            networks: None,
        }];
        let st = pool
            .install(|| study(&tiny(seed), &su, &gyrowheel_studies::Silent))
            .unwrap();
        serde_json::to_string(&st).unwrap()
    };
    let a = at(1, 3);
    assert_eq!(a, at(2, 3));
    assert_ne!(a, at(2, 4));
}
