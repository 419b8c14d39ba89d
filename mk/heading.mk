# Heading benchmark: a misaligned magnetometer's tilt-compensated heading without and with
# the accelerometer alignment (ironfit.align; docs/MODELS.md, "Accelerometer alignment (host)").
#   make bench-heading    print the table, write bench/heading/RESULTS.md and results.json
#   make heading-figure   docs/img/heading_alignment.png (one recording, plain vs aligned)
# Its lint runs in lint-python (mk/python.mk); its tests in host_tools/tests/test_align.py.

HEADING_DIR := bench/heading

.PHONY: bench-heading
bench-heading: setup-venv core-lib
	$(PY) $(HEADING_DIR)/run_heading.py

BENCH_TARGETS += bench-heading

# The README's figure (docs/img/heading_alignment.png); needs matplotlib (the dev extra has it).
.PHONY: heading-figure
heading-figure: setup-venv
	$(PY) $(HEADING_DIR)/figure.py docs/img/heading_alignment.png
