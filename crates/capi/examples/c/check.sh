#!/usr/bin/env bash
# The C example against `cargo xtask estimate`, bit for bit, on data made by the
# project's own commands (run by .ci/run; takes a minute or two after the tests):
#
# 1. the static libraries: the std one (file loading) and the no_std one (the flight
#    form: --no-default-features, fma, panic=abort, its own panic handler);
# 2. a paper model (campaign + a quick `train`), a coupled model (disc campaign +
#    `calibrate`) and telemetry (`steady` of another unit, unit-a, at conditions
#    inside and outside the envelopes);
# 3. the reference rates: `cargo xtask estimate` with each model;
# 4. the C program, compiled with gcc -Wall -Wextra -pedantic -Werror: loading each
#    model file (batch of columns, batch of rows, one call per row), and with each model
#    embedded as C source (`embed_model_c`), linked once against the std and once
#    against the no_std library; every output compared with the reference bit for bit.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../../../.." && pwd)"
cd "$ROOT"
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"
NOSTD_TARGET="$TARGET/capi-nostd"
W="$(mktemp -d)"
trap 'rm -rf "$W"' EXIT
MAKE=(make -s -f crates/capi/examples/c/Makefile CC="${CC:-gcc}")

echo "== capi: static libraries (std, and no_std for flight builds)"
cargo build -q -p gyrowheel-capi --release --lib --examples
mkdir -p "$W/lib-std" "$W/lib-nostd"
cp "$TARGET/release/libgyrowheel_capi.a" "$W/lib-std/"
cargo rustc -q -p gyrowheel-capi --release --no-default-features --features fma,panic-handler \
    --crate-type staticlib --target-dir "$NOSTD_TARGET" -- -C panic=abort
cp "$NOSTD_TARGET/release/libgyrowheel_capi.a" "$W/lib-nostd/"
# On a hosted target the precompiled `core` refers to the unwinding personality even in
# a panic=abort build; nothing calls it (bare-metal targets do not need this stub).
printf 'void rust_eh_personality(void);\nvoid rust_eh_personality(void) {}\n' >"$W/eh_stub.c"
declare -A EXTRA=([std]="" [nostd]="$W/eh_stub.c")
COMPARE="$TARGET/release/examples/compare_rates"
EMBED="$TARGET/release/examples/embed_model_c"

echo "== capi: models and telemetry from the project's commands"
cargo xtask campaign --unit assets/units/design.ron --grid paper --method steady --out "$W/paper"
printf '(baseline: physics, ga: (population: 20, generations: 3), trainbr: (epochs: 100))\n' >"$W/train-quick.ron"
cargo xtask train --data "$W/paper/campaign.csv" --config "$W/train-quick.ron" --output "$W/paper.ron"
[ "$(grep -c 'baseline: \[' "$W/paper.ron")" = 4 ] # the physics baselines, as the pipeline's models have
cargo xtask campaign --unit assets/units/design.ron --grid disc \
    --config assets/campaign-coupled.ron --out "$W/coupled"
cargo xtask calibrate --raw "$W/coupled/rate_table_raw.csv" --output "$W/coupled.ron"
# conditions: tilt 0-5 deg (4 is the edge), directions 0-300 deg (the paper's sector is
# 0-90), spin 125-190 rad/s (trained 133.52-180.64), rates about x, y and both
awk 'BEGIN {
    pi = atan2(0, -1); print "phi_x,phi_y,omega_s,omega_cx,omega_cy"
    nt = split("0 1.3 2.7 4 5", t, " "); nl = split("0 30 60 90 135 300", l, " ")
    ns = split("125 140 157.08 175 190", s, " ")
    nr = split("0.03,0 0,-0.02 0.01,0.015", r, " ")
    for (a = 1; a <= nt; a++) for (b = 1; b <= nl; b++) for (c = 1; c <= ns; c++) for (d = 1; d <= nr; d++) {
        phi = t[a] * pi / 180; lam = l[b] * pi / 180; split(r[d], w, ",")
        printf "%.17g,%.17g,%s,%s,%s\n", phi * cos(lam), phi * sin(lam), s[c], w[1], w[2]
    }
}' >"$W/conditions.csv"
# `steady` refuses conditions outside the unit's envelope, so the telemetry comes from
# unit-a with its envelope widened to the conditions above (tilt 5°, spin 120-200):
# outside the *models'* envelopes, which the estimates must flag.
sed 's/envelope: (tilt_max_deg: 4.0, spin_min: 133.52, spin_max: 180.64)/envelope: (tilt_max_deg: 5.0, spin_min: 120.0, spin_max: 200.0)/' \
    assets/units/unit-a.ron >"$W/unit-a-wide.ron"
grep -q "tilt_max_deg: 5.0" "$W/unit-a-wide.ron"
cargo xtask steady --unit "$W/unit-a-wide.ron" --input "$W/conditions.csv" --output "$W/telemetry.csv"
for kind in paper coupled; do
    cargo xtask estimate --model "$W/$kind.ron" --input "$W/telemetry.csv" --output "$W/ref-$kind.csv"
done

echo "== capi: the C example, loading the model files"
"${MAKE[@]}" OUT="$W" LIBDIR="$W/lib-std" "$W/estimate"
for kind in paper coupled; do
    for mode in columns rows single; do
        "$W/estimate" --mode "$mode" "$W/$kind.ron" "$W/telemetry.csv" "$W/c-$kind-$mode.csv"
        "$COMPARE" "$W/c-$kind-$mode.csv" "$W/ref-$kind.csv"
    done
done

echo "== capi: the C example with the models embedded as C source (std and no_std library)"
for kind in paper coupled; do
    code=1
    [ "$kind" = coupled ] && code=2
    "$EMBED" "$W/$kind.ron" >"$W/${kind}_data.c"
    for lib in std nostd; do
        mkdir -p "$W/$kind-$lib"
        "${MAKE[@]}" OUT="$W/$kind-$lib" LIBDIR="$W/lib-$lib" EMBED="$W/${kind}_data.c" KIND="$code" EXTRA="${EXTRA[$lib]}" \
            "$W/$kind-$lib/estimate_embedded"
        for mode in columns single; do
            "$W/$kind-$lib/estimate_embedded" --mode "$mode" "$W/telemetry.csv" "$W/c-embedded-$kind-$lib-$mode.csv"
            "$COMPARE" "$W/c-embedded-$kind-$lib-$mode.csv" "$W/ref-$kind.csv"
        done
    done
done
# the no_std library refuses file loading with its code, and says so
"${MAKE[@]}" OUT="$W/paper-nostd" LIBDIR="$W/lib-nostd" EXTRA="${EXTRA[nostd]}" "$W/paper-nostd/estimate"
if "$W/paper-nostd/estimate" "$W/paper.ron" "$W/telemetry.csv" "$W/never.csv" 2>"$W/nostd.err"; then
    echo "the no_std library loaded a model file" >&2
    exit 1
fi
grep -q "code 12" "$W/nostd.err"
test ! -e "$W/never.csv"
echo "capi C example: 14 outputs (6 file-loaded, 8 embedded) identical to cargo xtask estimate bit for bit"
