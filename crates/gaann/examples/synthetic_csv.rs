//! Writes the synthetic campaign table of the paper grid (287 rows) as CSV:
//! `cargo run --release -p gyrowheel-gaann --example synthetic_csv -- out.csv`.
fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "synthetic_campaign.csv".into());
    let d = gyrowheel_gaann::synthetic_campaign();
    let mut s = String::from("phi_x,phi_y,omega_s,k_tx,k_ty,delta_rex,delta_rey\n");
    for k in 0..d.n_rows() {
        s.push_str(&format!(
            "{:?},{:?},{:?},{:?},{:?},{:?},{:?}\n",
            d.phi_x[k],
            d.phi_y[k],
            d.omega_s[k],
            d.k_tx[k],
            d.k_ty[k],
            d.delta_rex[k],
            d.delta_rey[k]
        ));
    }
    if let Err(e) = std::fs::write(&path, s) {
        eprintln!("{path}: {e}");
        std::process::exit(1);
    }
}
