//! `cargo xtask fit --raw R --output O`: the least-squares fit of Eq. (20) to a raw
//! rate-table file (simulated or measured in a lab, same format: columns by name,
//! extra columns allowed); writes campaign.csv and its provenance sidecar. A
//! malformed file gets an error naming the file and the line, and nothing is written.
use anyhow::{Context, Result};
use gyrowheel_io::Provenance;
use gyrowheel_ratetable::{campaign_table, read_raw};
use std::path::PathBuf;

/// Arguments of `cargo xtask fit`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Raw rate-table measurements (CSV): axis, phi_x, phi_y, omega_s, table_rate, i_x, i_y.
    #[arg(long)]
    pub raw: PathBuf,
    /// Output campaign table (CSV).
    #[arg(long)]
    pub output: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    gyrowheel_io::check_distinct(&[("--raw", &args.raw)], &[("--output", &args.output)])?;
    let data = read_raw(&args.raw)?;
    let fits = data.fit()?;
    let table = campaign_table(&fits);
    if let Some(dir) = args.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create the output directory", dir.display()))?;
    }
    let provenance = Provenance {
        tool: "cargo xtask fit".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: None,
        inputs: vec![args.raw.display().to_string()],
        config: serde_json::json!({
            "method": "least squares of Eq. (20) per condition (phi_x, phi_y, omega_s), grouped exactly",
            "rows": data.rows.len(),
            "conditions": fits.len(),
        }),
    };
    table.write_set(&args.output, &provenance)?;
    eprintln!(
        "fit: {} conditions from {} tests -> {}",
        fits.len(),
        data.rows.len(),
        args.output.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// A fresh directory under the system temporary directory (no tempfile in xtask).
    struct Tmp(PathBuf);
    impl Tmp {
        fn new() -> Tmp {
            static N: AtomicUsize = AtomicUsize::new(0);
            let p = std::env::temp_dir().join(format!(
                "xtask-fit-test-{}-{}",
                std::process::id(),
                N.fetch_add(1, Ordering::Relaxed)
            ));
            std::fs::create_dir_all(&p).unwrap();
            Tmp(p)
        }
        fn path(&self) -> &std::path::Path {
            &self.0
        }
    }
    impl Drop for Tmp {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn write(dir: &std::path::Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    const GOOD: &str = "axis,phi_x,phi_y,omega_s,table_rate,i_x,i_y,lab_note\n\
        x,0.01,0,150,-0.05,0.1,1.0,a\nx,0.01,0,150,0.05,0.1,-1.0,b\n\
        y,0.01,0,150,-0.05,-1.0,0.2,c\ny,0.01,0,150,0.05,1.0,0.2,d\n";

    #[test]
    fn fit_writes_campaign_and_sidecar() {
        let d = Tmp::new();
        let raw = write(d.path(), "raw.csv", GOOD);
        let out = d.path().join("sub/campaign.csv");
        run(Args {
            raw,
            output: out.clone(),
        })
        .unwrap();
        let t = gyrowheel_io::Table::read(&out).unwrap();
        assert_eq!(t.len(), 1);
        assert_eq!(t.f64_column("k_ty").unwrap()[0], 0.05);
        assert!(Provenance::sidecar_path(&out).exists());
    }

    #[test]
    fn malformed_raw_files_write_nothing() {
        let cases = [
            ("missing column", GOOD.replace(",i_y,", ",current,")),
            ("nan", GOOD.replace("0.1,1.0,a", "NaN,1.0,a")),
            ("inf", GOOD.replace("-1.0,0.2,c", "-inf,0.2,c")),
            (
                "axis",
                GOOD.replace("y,0.01,0,150,0.05", "z,0.01,0,150,0.05"),
            ),
            (
                "one rate",
                GOOD.replace("y,0.01,0,150,-0.05", "y,0.01,0,150,0.05"),
            ),
            ("one axis", GOOD.replace("y,0.01", "x,0.01")),
            ("empty", String::new()),
        ];
        for (what, text) in cases {
            let d = Tmp::new();
            let raw = write(d.path(), "raw.csv", &text);
            let out = d.path().join("out/campaign.csv");
            let e = run(Args {
                raw,
                output: out.clone(),
            })
            .unwrap_err()
            .to_string();
            assert!(e.contains("raw.csv"), "{what}: {e}");
            assert!(
                !d.path().join("out").exists(),
                "{what}: output directory created"
            );
        }
    }
}
