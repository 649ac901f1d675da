# tsa-triad: `make` sets up, generates and validates; `make test` runs the tests.
PYTHON   ?= python3
VENV     := .venv
PY       := $(VENV)/bin/python
PARAMS   ?= params/paper_auto.toml
OUT      ?= generated
PRECISION ?= double
INSTALLED := $(VENV)/.installed
GEN_INPUTS := $(wildcard derive/*.py derive/*/*.py derive/*/*/*.py) $(wildcard templates/*/*.jinja templates/*/*/*.jinja) pyproject.toml \
	$(wildcard firmware/footprint.json)
STAMP    := $(OUT)/.stamp-$(subst /,_,$(PARAMS))-$(PRECISION)

.PHONY: rust-test prove prove-ci misra mutants mutants-quick paper-bundle all generate errata validate check-generated test clean help fuzz bench firmware-test deps fmu footprint exports montecarlo sweep chain zoo arm-zoo
# System packages the tests use (Debian): compilers, the Cortex-M toolchain, QEMU, valgrind, a headless
# Chromium that opens the report the way a person does, Frama-C (make prove) and cppcheck (its MISRA addon).
APT_PACKAGES := gcc make cmake python3-venv valgrind gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm chromium-headless-shell \
	frama-c-base cppcheck
FUZZ_INPUTS ?= 1000000
.DEFAULT_GOAL := all
# One BLAS thread per process (derive/__init__.py says why: tiny matrices, 200x slower expm on a loaded machine).
export OPENBLAS_NUM_THREADS ?= 1
export OMP_NUM_THREADS ?= 1
# The Rust target's test (make rust-test, tests/test_rust.py) needs cargo >= 1.77, which Debian 12 does not
# package: rustup's, where the machine has it, is put on PATH for every recipe.
CARGO_BIN := $(wildcard $(HOME)/.cargo/bin)
ifneq ($(CARGO_BIN),)
export PATH := $(CARGO_BIN):$(PATH)
endif

all: generate validate

# The paper's experiments in closed loop against the generated C: report/index.html. `validate run` uses both
# cores itself; the later stages run two at a time (each adds its part to report/metrics.json under a lock):
# faults beside the design figures, then the feedforward study (which reuses the tuned file faults wrote
# into report/tuned/; its runs on two workers of its own, VALIDATE_WORKERS) beside the arm.
BOTH = a=$$!; $(1); b=$$?; wait $$a && exit $$b
validate: generate | $(INSTALLED)
	$(PY) -m validate run --params params/paper.toml --out report
	$(PY) -m validate faults --out report & $(call BOTH,$(PY) -m validate figures --params params/paper.toml --out report)
	$(PY) -m validate feedforward --out report & $(call BOTH,$(PY) -m validate chain --params params/arm3.toml --out report)

# Slow studies (not part of `make`): thousands of plants on Dask, and a design sweep.
montecarlo: generate | $(INSTALLED)
	$(PY) -m validate montecarlo --params params/paper.toml --samples 1000 --out report

# Every stage of the toolchain on 200 designs drawn from params/space.toml (slow: about half an hour on 2 cores;
# results/zoo200.json, docs/zoo.md).
zoo: | $(INSTALLED)
	$(PY) -m validate zoo --samples 200 --seed 1 --out report

arm-zoo: | $(INSTALLED)
	$(PY) -m validate zoo --arms 20 --seed 1 --out report

sweep: generate | $(INSTALLED)
	$(PY) -m validate sweep --params params/paper.toml geometry.r=0.010:0.016:4 string.f_min=3.0:3.5:3 --out report

chain: | $(INSTALLED)
	$(PY) -m derive chain --params params/arm3.toml --out build/arm3

help:
	@echo "make deps            (root, Debian) install the system packages the tests use"
	@echo "make                 set up .venv, generate generated/ from params/paper_auto.toml, validate into report/"
	@echo "make validate        run the paper's experiments against the generated C: report/index.html"
	@echo "make montecarlo      1000 sampled plants per configuration on Dask (slow): report/montecarlo.json"
	@echo "make sweep           a design sweep of the triad radius and f_min on Dask (slow): report/sweep.json"
	@echo "make zoo             the toolchain on 200 designs of params/space.toml on Dask (slow): report/zoo.json"
	@echo "make arm-zoo         20 arms of 3 sampled segments through derive chain and validate chain: report/arms.json"
	@echo "make chain           the default 3-segment arm's outputs: build/arm3/"
	@echo "make generate PARAMS=my_joint.toml OUT=build/my_joint [PRECISION=float]   (generated/ is params/paper_auto.toml's)"
	@echo "make paper-bundle    build/paper/: the bundle of params/paper.toml with Table II's printed gains"
	@echo "make errata          check the paper's printed formulas against the derivation"
	@echo "make test            run the test suite (includes check-generated)"
	@echo "make mutants         apply each curated fault of tests/mutants/ and run the tests that must catch it: build/mutants/report.md"
	@echo "make mutants-quick   the CI subset of make mutants"
	@echo "make fuzz            10^6 hostile inputs to the controller step under ASan + UBSan"
	@echo "make fmu             build/fmu/triad_controller.fmu and triad_plant.fmu (FMI 2.0 co-simulation, linux64)"
	@echo "make firmware-test   the float bundle on QEMU's Cortex-M4F, compared with the host"
	@echo "make rust-test       cargo test of $(OUT)/rust (the bundle as a Rust crate): the QEMU vectors, bit for bit as the C"
	@echo "make exports         build/export/paper.xml (MuJoCo MJCF) and paper.urdf (ROS, Pinocchio)"
	@echo "make footprint       the float bundle's Cortex-M4F code, data and stack: build/footprint/footprint.md;"
	@echo "                     generated/c's per optional feature: firmware/footprint.md (its README quotes it)"
	@echo "make prove           Frama-C EVA on every bundle variant, in-range and NaN/inf inputs: build/prove/report.md"
	@echo "make prove-ci        the same for the default (double, velocity, plain) and the float variant"
	@echo "make bench           benchmarks against hand-written C, CasADi/SymPy from Python, NumPy: bench/results.md"

# Install the system packages (as root, Debian) that the tests use.
deps:
	apt-get update -qq
	DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $(APT_PACKAGES) > /dev/null
	@cargo --version 2>/dev/null | awk '{ split($$2, v, "."); if (v[1] > 1 || v[2] >= 77) ok = 1 } END { exit !ok }' \
		|| { echo "make deps: cargo >= 1.77 not found (install Rust with rustup; Debian 12's cargo is too old)" >&2; exit 2; }

$(INSTALLED): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --disable-pip-version-check -e '.[dev]'
	@touch $@

# A no-op when neither the parameter file nor the generator changed.
generate: $(STAMP)
$(STAMP): $(PARAMS) $(GEN_INPUTS) | $(INSTALLED)
	$(PY) -m derive generate --params $(PARAMS) --out $(OUT) --precision $(PRECISION)
	@rm -f $(OUT)/.stamp-*
	@touch $@

# The bundle of params/paper.toml, Table II's gains exactly as printed (they do not hold the loop in
# this model: build/paper/stability.json says so).
paper-bundle: | $(INSTALLED)
	$(PY) -m derive generate --params params/paper.toml --out build/paper

errata: $(OUT)/errata.json
$(OUT)/errata.json: $(wildcard derive/*.py derive/*/*.py) | $(INSTALLED)
	$(PY) -m derive errata --out $(OUT)

# The committed generated/ must equal a fresh generation for params/paper_auto.toml.
check-generated: | $(INSTALLED)
	$(PY) -m derive check-generated --params params/paper_auto.toml --golden generated --scratch build/check-generated

test: check-generated | $(INSTALLED)
	$(PY) -m pytest -n 2 --dist loadfile --no-loadscope-reorder

# The mutation run (tests/mutants/): each curated fault alone in a scratch copy, generated/ regenerated, the tests
# that must catch it run; build/mutants/report.md. A survivor fails. mutants-quick: the CI subset.
mutants: | $(INSTALLED)
	$(PY) -m tests.mutants.runner --jobs 2

mutants-quick: | $(INSTALLED)
	$(PY) -m tests.mutants.runner --quick --jobs 2

# Generated code and pipeline against the alternatives: bench/results.md (committed).
# The joint for other engines: build/export/paper.xml (MuJoCo) and paper.urdf (ROS, Pinocchio).
exports: | $(INSTALLED)
	$(PY) -m derive mjcf --params params/paper.toml --out build/export
	$(PY) -m derive urdf --params params/paper.toml --out build/export

# The float bundle's Cortex-M4F code, data and stack (arm-none-eabi-gcc): build/footprint/footprint.{md,json}.
# Then the committed bundle's, per optional feature: firmware/footprint.{json,md} (committed), which
# $(OUT)/c/README.md quotes when they are of its exact sources; so generate again.
# Not part of generation: the figures depend on the installed compiler, the generated sources must not.
footprint: generate | $(INSTALLED)
	$(PY) -m derive generate --params $(PARAMS) --out build/footprint/bundle --precision float > /dev/null
	$(PY) -m derive footprint --bundle build/footprint/bundle/c --out build/footprint
	$(PY) -m derive footprint --bundle $(OUT)/c --out firmware
	$(MAKE) generate

bench: generate | $(INSTALLED)
	$(PY) bench/run.py

# FMI 2.0 co-simulation FMUs of the controller and the plant (linux64), checked by FMPy in the tests.
fmu: | $(INSTALLED)
	$(PY) -m derive fmu --params $(PARAMS) --out build/fmu

# The float bundle on an emulated Cortex-M4F (QEMU mps2-an386) against host results.
firmware-test: | $(INSTALLED)
	timeout 300 $(PY) -m validate.experiments.firmware --out build/firmware
	timeout 300 $(PY) -m validate.experiments.firmware --out build/firmware-ff --feedforward
	timeout 300 $(PY) -m validate.experiments.firmware --out build/firmware-adapt --adapt
	timeout 300 $(PY) -m validate.experiments.firmware --out build/firmware-observer --observer

# The bundle as a Rust crate ($(OUT)/rust, and a float one): cargo test (--offline when the pinned cc crate is cached)
# on the host, the struct layouts against the C compiler's and the QEMU test's vectors bit for bit as the C.
rust-test: generate | $(INSTALLED)
	$(PY) -m pytest -q tests/test_rust.py

# The controller step under ASan + UBSan, double and float bundles.
fuzz: | $(INSTALLED)
	$(PY) -m derive generate --params params/paper_auto.toml --out build/fuzz-float --precision float > /dev/null
	fuzz/run.sh generated/c $(FUZZ_INPUTS)
	fuzz/run.sh build/fuzz-float/c $(FUZZ_INPUTS)
	fuzz/run.sh generated/c $(FUZZ_INPUTS) 1 1
	fuzz/run.sh generated/c $(FUZZ_INPUTS) 1 1 1
	fuzz/run.sh build/fuzz-float/c $(FUZZ_INPUTS) 1 1
	fuzz/run.sh generated/c $(FUZZ_INPUTS) 1 0 0 1
	fuzz/run.sh build/fuzz-float/c $(FUZZ_INPUTS) 1 1 1 1

# Frama-C's EVA on the bundle: every variant (output mode x plain/feedforward/adaptation x precision), an
# unbounded loop of steps with inputs over the parameter file's ranges, and with NaN/inf inputs too.
# build/prove/report.md; one verdict line per variant; fails on any alarm. prove-ci: the two CI variants.
prove: | $(INSTALLED)
	$(PY) -m validate.prove --params $(PARAMS) --out build/prove

prove-ci: | $(INSTALLED)
	$(PY) -m validate.prove --params $(PARAMS) --out build/prove-ci --variants double-velocity-plain,float-velocity-plain

clean:
	rm -rf build $(OUT)/.stamp-*
