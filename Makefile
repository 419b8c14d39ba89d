# ironfit: one entry point for build, tests and the demo.
#   make setup   install what is missing (apt packages as root, .venv)
#   make test    every test suite (the README's test command; .ci/run calls it)
#   make demo    the demo calibration on the simulated board
#   make help    the other targets
.DEFAULT_GOAL := help
SHELL := /bin/bash

include mk/config.mk
include mk/setup.mk
include mk/avr.mk
-include mk/native.mk
-include mk/python.mk
-include mk/firmware.mk
-include mk/sim.mk
-include mk/examples.mk
-include mk/bench.mk
-include mk/device.mk
-include mk/avr_tests.mk
-include mk/demo.mk
-include mk/accuracy.mk
-include mk/heading.mk
-include mk/stress.mk

.PHONY: help test bench clean
help:
	@echo "make setup        install apt packages (as root) and the Python venv"
	@echo "make test         run every test suite"
	@echo "make demo         run the demo calibration in the simulator"
	@echo "make firmware     build the Uno and Mega firmware (build/avr/*/ironfit.hex)"
	@echo "make examples     build the libraries' example sketches (build/avr/*/EXAMPLE.hex)"
	@echo "make flash PORT=/dev/ttyACM0 [BOARD=uno|mega]   flash a board with avrdude"
	@echo "make bench        print the benchmark tables"

# Suites run one after the other so their output stays readable.
test: setup
	@set -e; for t in $(TEST_TARGETS); do echo "=== $$t"; $(MAKE) --no-print-directory $$t; done
	@echo "=== all test suites passed"

# Benchmarks print their tables; fragments append to BENCH_TARGETS.
bench: setup
	@set -e; for t in $(BENCH_TARGETS); do echo "=== $$t"; $(MAKE) --no-print-directory $$t; done

clean:
	rm -rf build
