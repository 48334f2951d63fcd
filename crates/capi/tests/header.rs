//! The committed header `include/gyrowheel.h` is what cbindgen generates from the
//! crate now. Regenerate with `GYROWHEEL_BLESS=1 cargo test -p gyrowheel-capi --test header`.
use std::path::Path;

/// The `#define`s of unsigned quantities (flags, sizes, alignment, version) get a
/// `U` suffix (MISRA C:2012 rule 7.2), which cbindgen does not write.
fn misra_suffixes(h: &str) -> String {
    let unsigned = [
        "GW_FLAG_",
        "GW_VERSION_",
        "GW_PAPER_ESTIMATOR_SIZE",
        "GW_COUPLED_ESTIMATOR_SIZE",
        "GW_EXTENDED_ESTIMATOR_SIZE",
        "GW_PAPER_F32_ESTIMATOR_SIZE",
        "GW_COUPLED_F32_ESTIMATOR_SIZE",
        "GW_ESTIMATOR_ALIGN",
    ];
    let mut out = String::with_capacity(h.len() + 64);
    for line in h.split_inclusive('\n') {
        let body = line.trim_end_matches('\n');
        let mut w = body.split(' ');
        match (w.next(), w.next(), w.next(), w.next()) {
            (Some("#define"), Some(name), Some(v), None)
                if unsigned.iter().any(|p| name.starts_with(p))
                    && v.bytes().all(|b| b.is_ascii_digit()) =>
            {
                out.push_str(&format!("#define {name} {v}U"));
                out.push_str(&line[body.len()..]);
            }
            _ => out.push_str(line),
        }
    }
    out
}

#[test]
fn committed_header_is_up_to_date() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let bindings = cbindgen::Builder::new()
        .with_config(config)
        .with_src(dir.join("src/lib.rs"))
        .generate()
        .expect("cbindgen generates the header");
    let mut fresh = Vec::new();
    bindings.write(&mut fresh);
    let fresh = misra_suffixes(&String::from_utf8(fresh).expect("UTF-8 header"));
    assert!(fresh.is_ascii(), "the header must be ASCII only");
    let path = dir.join("include/gyrowheel.h");
    if std::env::var_os("GYROWHEEL_BLESS").is_some() {
        std::fs::write(&path, &fresh).expect("writing the header");
        return;
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    if committed != fresh {
        let line = committed
            .lines()
            .zip(fresh.lines())
            .position(|(a, b)| a != b)
            .map_or(committed.lines().count().min(fresh.lines().count()), |k| k)
            + 1;
        panic!(
            "{} is out of date (first difference at line {line}); regenerate it with \
             `GYROWHEEL_BLESS=1 cargo test -p gyrowheel-capi --test header` and commit it",
            path.display()
        );
    }
    // the generated text has what a C caller needs
    for item in [
        "gw_paper_load",
        "gw_paper_init",
        "gw_coupled_estimate_columns",
        "gw_error_message",
        "#define GW_ERR_PANIC 13",
        "#define GW_FLAG_TILT 1U",
        "#define GW_VERSION_MAJOR 0U",
        "gw_abi_check",
        "gw_paper_f32_estimate",
        "#define GW_PAPER_F32_ESTIMATOR_SIZE 2304U",
        "GW_ALIGNED(64)",
    ] {
        assert!(fresh.contains(item), "header lacks `{item}`");
    }
}

#[test]
fn version_constants_are_the_crate_version_and_the_abi_check_uses_them() {
    use gyrowheel_capi::*;
    let v = |s: &str| s.parse::<u32>().unwrap();
    assert_eq!(GW_VERSION_MAJOR, v(env!("CARGO_PKG_VERSION_MAJOR")));
    assert_eq!(GW_VERSION_MINOR, v(env!("CARGO_PKG_VERSION_MINOR")));
    assert_eq!(GW_VERSION_PATCH, v(env!("CARGO_PKG_VERSION_PATCH")));
    let (p, c) = (
        size_of::<GwPaperEstimator>(),
        size_of::<GwCoupledEstimator>(),
    );
    assert_eq!(
        gw_abi_check(GW_VERSION_MAJOR, GW_VERSION_MINOR, p, c),
        GW_OK
    );
    assert_eq!(gw_abi_check(GW_VERSION_MAJOR + 1, 0, p, c), GW_ERR_ABI);
    assert_eq!(
        gw_abi_check(GW_VERSION_MAJOR, GW_VERSION_MINOR + 1, p, c),
        GW_ERR_ABI
    );
    assert_eq!(
        gw_abi_check(GW_VERSION_MAJOR, GW_VERSION_MINOR, p, c - 64),
        GW_ERR_ABI
    );
}
