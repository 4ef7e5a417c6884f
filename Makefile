# gonio: two commands for users (make demo, make test), a few for developers.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
MATURIN := $(VENV)/bin/maturin
export VIRTUAL_ENV := $(abspath $(VENV))
export PATH := $(abspath $(VENV))/bin:$(PATH)

.PHONY: demo test test-aarch64 dev build bench adversarial fuzz clean explore-load explore-schema explore-latency

# The virtual environment, in two layers read from pyproject.toml: what building
# and running gonio needs (make demo), then the [test] extra (make test, make bench:
# Mitsuba 3, dask, the explorer's server, the browser driver, notebooks).
define REQUIREMENTS
import sys, tomllib
toml = tomllib.load(open("pyproject.toml", "rb"))
extras = toml["project"]["optional-dependencies"]
def expand(names):
    for name in names:
        for r in extras[name]:
            yield from expand(r[len("gonio["):-1].split(",")) if r.startswith("gonio[") else [r]
print("\n".join([*toml["build-system"]["requires"], *toml["project"]["dependencies"], *expand(sys.argv[1:])]))
endef
export REQUIREMENTS

$(VENV)/.deps-demo: pyproject.toml Makefile
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	$(PY) -c "$$REQUIREMENTS" > $(VENV)/requirements-demo.txt
	$(PIP) install -q -r $(VENV)/requirements-demo.txt
	touch $@

$(VENV)/.deps-test: $(VENV)/.deps-demo
	$(PY) -c "$$REQUIREMENTS" test > $(VENV)/requirements-test.txt
	$(PIP) install -q -r $(VENV)/requirements-test.txt
	touch $@

# Release build of the Rust core into the venv.
build: $(VENV)/.deps-demo
	$(MATURIN) develop --release -q

# Editable debug install for developers.
dev: $(VENV)/.deps-demo
	$(MATURIN) develop -q

demo: build
	$(VENV)/bin/gonio demo

# The explorer's browser tests drive Debian's Chromium: installed when missing.
test: build $(VENV)/.deps-test
	@command -v chromium >/dev/null || (apt-get update -qq && apt-get install -y -qq chromium)
	@dpkg -s libllvm19 >/dev/null 2>&1 || (apt-get update -qq && apt-get install -y -qq libllvm19)
	cargo test --release --workspace --exclude gonio-py -q
	$(PY) -m pytest -q

# The aarch64 (NEON, every variant fused) build of the Rust core's tests, run
# under QEMU's user-mode emulation: the kernels no x86-64 machine executes.
# Needs rustup's aarch64-unknown-linux-gnu target (skipped with a message where
# it cannot be had) and Debian's cross linker and qemu-user (installed when
# missing). About 10 min of building on 2 idle cores, 6 min of emulated tests.
A64_TESTS ?= batch_kernels batch_uv robust_inputs smooth_bsdfs rough_bsdfs
test-aarch64:
	@rustup target list --installed 2>/dev/null | grep -q aarch64-unknown-linux-gnu || rustup target add aarch64-unknown-linux-gnu \
	  || { echo "test-aarch64: skipped: the Rust target aarch64-unknown-linux-gnu is not installed and cannot be added here"; exit 0; }
	@command -v qemu-aarch64 >/dev/null && command -v aarch64-linux-gnu-gcc >/dev/null \
	  || (apt-get update -qq && apt-get install -y -qq qemu-user gcc-aarch64-linux-gnu libc6-dev-arm64-cross)
	CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=aarch64-linux-gnu-gcc \
	CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_RUNNER="qemu-aarch64 -L /usr/aarch64-linux-gnu" \
	  cargo test --release -p gonio --target aarch64-unknown-linux-gnu --lib $(addprefix --test ,$(A64_TESTS)) -q

# Side-by-side benchmarks against Mitsuba 3 (needs Debian's libllvm19 for llvm_ad_rgb).
bench: build $(VENV)/.deps-test
	@dpkg -s libllvm19 >/dev/null 2>&1 || (apt-get update -qq && apt-get install -y -qq libllvm19)
	$(PY) benchmarks/run.py $(BENCH_ARGS)

# Long adversarial run: 10^7 evaluations (eval + pdf + sample) per model over its
# declared extremes (the count of each model is printed and checked), then 10^4
# random models and parameter sets (proptest).
adversarial:
	GONIO_ADVERSARIAL_PER_MODEL=10000000 cargo test --release -p gonio --test adversarial -- --nocapture
	PROPTEST_CASES=10000 cargo test --release -p gonio --test adversarial_random -- --nocapture

# Fuzz every parser for FUZZ_SECONDS each, one after another (libFuzzer via
# cargo-fuzz, nightly Rust), then print executions, coverage and corpus size per
# target (fuzz/work/summary.txt). A longer run: make fuzz FUZZ_SECONDS=120 (about
# 20 minutes). Crashes land in fuzz/artifacts/<target>/; copy each into
# fuzz/regressions/<target>/ so that `make test` keeps checking it.
FUZZ_SECONDS ?= 20
FUZZ_TARGETS := tensor merl xml serialized obj ply exr hdr png btf
fuzz:
	@command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz
	@rustup toolchain list | grep -q nightly || rustup toolchain install nightly --profile minimal
	fuzz/run.sh $(FUZZ_SECONDS) $(FUZZ_TARGETS)

# The explorer server under load: 16 clients on loopback for 30 s, no request may fail,
# beside 70 slow-header connections and 8 clients asking for the heaviest spheres.
explore-load: build $(VENV)/.deps-test
	$(PY) benchmarks/explore_load.py --clients 16 --slow 70 --heavy 8 --seconds 30

# Input-to-current latency of the explorer page in Chromium (a measurement for BENCHMARKS.md, not a test).
explore-latency: build
	$(PY) benchmarks/explore_latency.py --moves 40 --json benchmarks/results/explore_latency.json

# schemathesis against the explorer's OpenAPI schema, long: its coverage phase
# (every boundary and type variant of every field) and 500 generated requests per route.
explore-schema: build $(VENV)/.deps-test
	GONIO_SCHEMATHESIS_FULL=1 GONIO_SCHEMATHESIS_EXAMPLES=500 $(PY) -m pytest -q tests/test_explorer_schema.py

clean:
	cargo clean
	rm -rf $(VENV)
