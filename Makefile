# CIQR: firmware core, host tools and tests.
#
#   make run     the main demonstration (see README)
#   make test    everything CI checks: C unit tests under ASan/UBSan, the
#                Cortex-M4F cross-build and its budget checks, the Python tests
#   make bench   instruction counts of the hot calls (host, and the boards' cores
#                under QEMU -icount), cross-built sizes, link and simulator speed
#   make fuzz    timed libFuzzer runs of every tests/fuzz target (FUZZ_SECONDS each, clang)
#   make faults  the fault campaign: out/faults/report.md and report.json
#   make gen     regenerate the link codecs and spec tables from link_schema.json,
#                and the ctrl README's parameter table from the firmware's own
#
# Each target installs what it needs first: Debian packages (as root) and a
# virtual environment with the pinned Python packages of requirements.txt.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
BUILD  ?= build
# Restrict the C build to some modules, e.g. MODULES="kin gait" (empty: all).
MODULES ?=
CMAKE_MODULES := -DCIQR_MODULES="$(subst $(eval) ,;,$(strip $(MODULES)))"
GENERATOR := $(shell command -v ninja >/dev/null 2>&1 && echo "-G Ninja")

# Board images through PlatformIO (offline): board, budget, qemu-test.
include mk/board.mk

.PHONY: all deps venv core unit cross pytest test run bench clean fuzz-build fuzz fuzz-short faults gen

all: test

deps:
	@tools/install-deps.sh

venv: $(VENV)/.installed

$(VENV)/.installed: requirements.txt pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q --disable-pip-version-check -r requirements.txt
	$(VENV)/bin/pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e .
	@touch $@

# libciqr_core.so (the firmware core for the Python binding, and the firmware
# in the loop) and ciqr_fw_posix (the firmware as a host program), no sanitizers.
# Installed into the checkout's package (host/ciqr_host/_native/, not in git)
# by CMake's own install rules, the ones that put them into a wheel.
core: deps
	@cmake -S . -B $(BUILD)/host $(GENERATOR) -DCMAKE_BUILD_TYPE=Release -DCIQR_TESTS=OFF $(CMAKE_MODULES) >/dev/null
	@cmake --build $(BUILD)/host
	@cmake --install $(BUILD)/host --prefix host >/dev/null

# C unit tests, under AddressSanitizer and UndefinedBehaviorSanitizer.
unit: deps
	@cmake -S . -B $(BUILD)/asan $(GENERATOR) -DCMAKE_BUILD_TYPE=Debug -DCIQR_SANITIZE=ON $(CMAKE_MODULES) >/dev/null
	@cmake --build $(BUILD)/asan
	ctest --test-dir $(BUILD)/asan --output-on-failure -j2

# Cortex-M4F build of every module, checked for malloc/printf/double maths;
# the Cortex-M3 (OpenCM9.04, soft float) build too, its soft float measured.
cross: deps venv
	@cmake -S . -B $(BUILD)/cortex-m4 $(GENERATOR) -DCMAKE_BUILD_TYPE=MinSizeRel \
		-DCMAKE_TOOLCHAIN_FILE=cmake/arm-none-eabi.cmake $(CMAKE_MODULES) >/dev/null
	@cmake --build $(BUILD)/cortex-m4
	$(PY) tools/check_cross.py $(BUILD)/cortex-m4
	@cmake -S . -B $(BUILD)/cortex-m3 $(GENERATOR) -DCMAKE_BUILD_TYPE=MinSizeRel \
		-DCMAKE_TOOLCHAIN_FILE=cmake/arm-none-eabi-m3.cmake $(CMAKE_MODULES) >/dev/null
	@cmake --build $(BUILD)/cortex-m3
	$(PY) tools/check_cross.py $(BUILD)/cortex-m3 --soft-float

pytest: venv core board
	CIQR_CORE_LIB=$(abspath $(BUILD))/host/libciqr_core.so CIQR_SIM_LIB=$(abspath $(BUILD))/host/libciqr_simbus.so CIQR_FW_POSIX=$(abspath $(BUILD))/host/ciqr_fw_posix \
		$(PY) -m pytest -q tests/python

test: unit cross budget pytest fuzz-short

# libFuzzer targets of tests/fuzz (clang, from tools/install-deps.sh). `make
# test` replays their corpus and regressions in the gcc sanitizer build (ctest
# fuzz_replay.*) and runs each for FUZZ_SHORT_SECONDS; `make fuzz` for
# FUZZ_SECONDS each (report in build/fuzz/report.md).
FUZZ_SECONDS ?= 600
FUZZ_SHORT_SECONDS ?= 4
FUZZ_TARGETS := link_frame link_msg dxl store qtable params ctrl
fuzz-build: deps
	@cmake -S . -B $(BUILD)/fuzz $(GENERATOR) -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
		-DCMAKE_BUILD_TYPE=RelWithDebInfo -DCIQR_FUZZ=ON -DCIQR_SANITIZE=ON -DCIQR_TESTS=OFF $(CMAKE_MODULES) >/dev/null
	@cmake --build $(BUILD)/fuzz --target $(addprefix fuzz_,$(FUZZ_TARGETS))

# FUZZ_RUNS=10000000 stops each target at that many executions (FUZZ_SECONDS is then the cap).
FUZZ_RUNS ?=
fuzz: fuzz-build
	$(PYTHON) tools/fuzz.py --build $(BUILD)/fuzz --seconds $(FUZZ_SECONDS) $(if $(FUZZ_RUNS),--runs $(FUZZ_RUNS))

fuzz-short: fuzz-build
	$(PYTHON) tools/fuzz.py --build $(BUILD)/fuzz --seconds $(FUZZ_SHORT_SECONDS)

# The fault campaign against the POSIX firmware and the simulator (the short
# version runs in make test: tests/python/test_faults_campaign.py).
# The simulator sections run in FAULTS_WORKERS processes (default: one per core).
FAULTS_ARGS ?=
FAULTS_WORKERS ?= $(shell nproc)
faults: venv core
	CIQR_CORE_LIB=$(abspath $(BUILD))/host/libciqr_core.so CIQR_SIM_LIB=$(abspath $(BUILD))/host/libciqr_simbus.so \
		CIQR_FW_POSIX=$(abspath $(BUILD))/host/ciqr_fw_posix $(PY) tools/faults.py --out out/faults \
		--workers $(FAULTS_WORKERS) $(FAULTS_ARGS)

# The headline on the simulated robot, firmware in the loop: a servo dies
# mid-trot and the robot recovers by itself. First the damage library's entry
# for a lost rear-right leg (damage case A) is learned in simulation (the
# firmware's own Q-learner, 120 s), then the healthy robot trots with that
# table on board, its RR servos die 5 s in, and the firmware detects them,
# switches to SLMIC and steers back to its course with no host command.
# Each run prints its numbers and writes trajectory.png, telemetry.csv,
# telemetry.mcap and result.json in out/run/.
RUN_ENV = CIQR_CORE_LIB=$(abspath $(BUILD))/host/libciqr_core.so CIQR_SIM_LIB=$(abspath $(BUILD))/host/libciqr_simbus.so
run: venv core
	$(RUN_ENV) $(VENV)/bin/ciqr recover --method slmic --case A --out out/run/library-A
	$(RUN_ENV) $(VENV)/bin/ciqr recover-fault --leg RR --fault-at-s 5 --qtable out/run/library-A/qtable.json \
		--out out/run/fault-RR

bench: venv core cross board
	$(PY) tools/bench.py --build $(BUILD)
	$(PY) tools/bench_images.py --baseline-tree $(BUILD)/baseline/src
	$(PY) tools/bench_cores.py --baseline-tree $(BUILD)/baseline/src --json $(BUILD)/bench/cores.json
	CIQR_SIM_LIB=$(abspath $(BUILD))/host/libciqr_simbus.so $(PY) tools/bench_bus.py --tick-json $(BUILD)/bench/cores.json
	$(PY) tools/bench_link.py --firmware $(BUILD)/host/ciqr_fw_posix --baseline-firmware $(BUILD)/baseline/bench/ciqr_fw_posix
	CIQR_CORE_LIB=$(abspath $(BUILD))/host/libciqr_core.so CIQR_SIM_LIB=$(abspath $(BUILD))/host/libciqr_simbus.so \
		CIQR_FW_POSIX=$(abspath $(BUILD))/host/ciqr_fw_posix $(PY) tools/bench_sim.py
	CIQR_CORE_LIB=$(abspath $(BUILD))/host/libciqr_core.so CIQR_SIM_LIB=$(abspath $(BUILD))/host/libciqr_simbus.so \
		CIQR_FW_POSIX=$(abspath $(BUILD))/host/ciqr_fw_posix $(PY) tools/bench_studies.py

# Generated files are committed; tests/python/test_link_schema.py and
# test_params_readme.py fail in make test when one is stale.
gen: venv core
	$(PY) tools/gen_link.py
	CIQR_CORE_LIB=$(abspath $(BUILD))/host/libciqr_core.so $(PY) tools/gen_params_table.py

clean:
	rm -rf $(BUILD)
