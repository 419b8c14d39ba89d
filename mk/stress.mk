# Stress run: how often the Uno's and the Mega's engines answer wrongly over a grid wider
# than the accuracy suite (coverage x noise x axis ratio x samples x spikes x seeds;
# docs/ACCURACY.md, "Stress run").
#   make bench-stress     print the tables, write bench/stress/RESULTS.md (about a minute)
# Its lint runs in lint-python (mk/python.mk); the board path it scores is the accuracy
# suite's (host_tools/tests/test_baselines.py tests it).

STRESS_DIR := bench/stress

.PHONY: bench-stress
bench-stress: setup-venv core-lib
	$(PY) $(STRESS_DIR)/run_stress.py

BENCH_TARGETS += bench-stress
