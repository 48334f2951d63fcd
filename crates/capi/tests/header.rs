//! The committed header `include/gyrowheel.h` is what cbindgen generates from the
//! crate now. Regenerate with `GYROWHEEL_BLESS=1 cargo test -p gyrowheel-capi --test header`.
use std::path::Path;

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
    let fresh = String::from_utf8(fresh).expect("UTF-8 header");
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
        "GW_ALIGNED(64)",
    ] {
        assert!(fresh.contains(item), "header lacks `{item}`");
    }
}
