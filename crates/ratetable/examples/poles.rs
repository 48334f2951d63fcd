use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::sim::*;
fn main() {
    let unit = Unit::design();
    for hs in [
        vec![2, -2],
        vec![2, -2, 4],
        vec![2, -2, 4, -4],
        vec![1, -1, 2, -2, 4, -4],
    ] {
        for ws in [133.52, 180.64] {
            let mut line = format!("ws {ws} h {hs:?}:");
            for res in [0.02, 0.03, 0.05, 0.08, 0.1] {
                let mut g = LoopGains::default();
                g.harmonics = hs.clone();
                g.resonant = res;
                let c = Controller::design(&unit.design, ws, 0.0, 0.0, &g);
                let a = c.linear_closed_loop(c.j, c.h, c.k_d);
                let ev: Vec<_> = a.complex_eigenvalues().iter().cloned().collect();
                let m = ev.iter().map(|e| e.re).fold(f64::MIN, f64::max);
                line += &format!("  r{res}: {m:.2}");
            }
            println!("{line}");
        }
    }
}
