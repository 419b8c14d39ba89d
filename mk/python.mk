# Python host tools (host_tools/): tests, lint and the host benchmarks (bench/host/).
#   make test-python   pytest -q host_tools/tests (needs the C core: builds core-lib first;
#                      the simulator's own suites run in test-sim)
#   make lint-python   ruff on host_tools/, bench/ (host, avr, size, accuracy, heading, stress), test/firmware/
#   make bench-host    reference speed, core vs reference, truth recovery tables
# core-lib is defined in mk/native.mk; the C engine tests fail (not skip) here
# if build/native/libironfit.so is missing.

RUFF := $(VENV)/bin/ruff

.PHONY: test-python lint-python bench-host
test-python: setup-venv core-lib
	IRONFIT_REQUIRE_CORE=1 $(PYTEST) -q host_tools/tests --ignore-glob='*test_simulator*' --ignore-glob='*test_e2e*'

lint-python: setup-venv
	$(RUFF) check host_tools
	$(RUFF) check --config host_tools/pyproject.toml bench/host bench/avr bench/size bench/accuracy bench/heading bench/stress test/firmware

bench-host: setup-venv core-lib
	$(PY) bench/host/bench_reference_speed.py
	$(PY) bench/host/bench_core_vs_reference.py
	$(PY) bench/host/bench_truth_recovery.py

TEST_TARGETS += test-python lint-python
BENCH_TARGETS += bench-host
