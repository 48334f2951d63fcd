# Builds the C example against the gyrowheel-capi static library and header.
#
#   cargo build -p gyrowheel-capi --release            # -> target/release/libgyrowheel_capi.a
#   make -C crates/capi/examples/c                     # -> estimate (loads model files)
#   cargo run --release -p gyrowheel-capi --example embed_model_c -- MODEL.ron > model_data.c
#   make -f crates/capi/examples/c/Makefile estimate_embedded EMBED=model_data.c KIND=1   # 1 paper, 2 coupled; -f, not -C: EMBED and OUT are relative to where make runs
#
# LIBDIR is where libgyrowheel_capi.a is (default: the workspace's target/release, or
# $CARGO_TARGET_DIR/release); OUT where the programs go.
CC ?= gcc
CFLAGS ?= -std=c11 -O2 -Wall -Wextra -pedantic -Werror
ROOT := $(abspath $(dir $(lastword $(MAKEFILE_LIST)))/../../../..)
INCLUDE := $(ROOT)/crates/capi/include
LIBDIR ?= $(if $(CARGO_TARGET_DIR),$(CARGO_TARGET_DIR),$(ROOT)/target)/release
OUT ?= .
EMBED ?= model_data.c
KIND ?= 1
# more C sources or objects to link (e.g. check.sh's stub for the no_std library on a hosted target)
EXTRA ?=
# what the static library needs from the system (`cargo rustc -p gyrowheel-capi
# --release --crate-type staticlib -- --print native-static-libs`)
LDLIBS ?= -lgcc_s -lutil -lrt -lpthread -lm -ldl -lc
SRC := $(dir $(lastword $(MAKEFILE_LIST)))

.PHONY: all
all: $(OUT)/estimate

$(OUT)/estimate: $(SRC)estimate.c $(INCLUDE)/gyrowheel.h $(LIBDIR)/libgyrowheel_capi.a
	$(CC) $(CFLAGS) -I$(INCLUDE) $(SRC)estimate.c $(EXTRA) $(LIBDIR)/libgyrowheel_capi.a $(LDLIBS) -o $@

$(OUT)/estimate_embedded: $(SRC)estimate.c $(EMBED) $(INCLUDE)/gyrowheel.h $(LIBDIR)/libgyrowheel_capi.a
	$(CC) $(CFLAGS) -DGW_EMBEDDED=$(KIND) -I$(INCLUDE) $(SRC)estimate.c $(EMBED) $(EXTRA) $(LIBDIR)/libgyrowheel_capi.a $(LDLIBS) -o $@
