# qf: the two commands a user needs. Each sets everything up on first use.
SHELL := /bin/bash
MISSION ?= missions/paper_scenario.yaml
DURATION ?=
RUN_ARGS ?=

.PHONY: setup run bench test test-unit test-integration test-fleet test-soak test-long lint clean

setup:
	@tools/setup.sh

run: setup
	@source tools/qf_env.sh && python tools/run_mission.py --mission $(MISSION) \
	  $(if $(DURATION),--duration $(DURATION)) $(RUN_ARGS)

# The benchmark suite: a table, bench.json and docs/performance.md (about 15-20 min on
# 2 cores). Not part of `test`: it needs a quiet machine. BENCH_ARGS=--quick checks it.
BENCH_ARGS ?=
bench: setup
	@source tools/qf_env.sh && python tools/bench.py $(BENCH_ARGS)

# pytest exits 5 when it collected no test: that is a failure here too. The unit tests
# run on two workers, a file per worker (each file keeps its own ROS domain); the graph
# tests one at a time, since each run uses both cores; their slowest are listed (CI's budget).
UNIT_ARGS := -n 2 --dist loadfile
GRAPH_ARGS := --durations=15 --durations-min=20
test: setup lint
	@source tools/qf_env.sh && python -m pytest test/unit -q $(UNIT_ARGS) \
	  && python -m pytest test/integration -q $(GRAPH_ARGS)

test-unit: setup
	@source tools/qf_env.sh && python -m pytest test/unit -q $(UNIT_ARGS)

test-integration: setup
	@source tools/qf_env.sh && python -m pytest test/integration -q $(GRAPH_ARGS)

# The 49-quadcopter lockstep fleet alone, printing its real-time factor (QF_LONG=1: whole plan).
test-fleet: setup
	@source tools/qf_env.sh && python -m pytest test/integration/test_fleet_lockstep.py -q -s

# The soak alone, its figures shown (QF_SOAK=1: two hours of sim time; QF_SOAK_MINUTES=M).
test-soak: setup
	@source tools/qf_env.sh && QF_SOAK_MINUTES=$${QF_SOAK_MINUTES:-10} \
	  python -m pytest test/integration/test_soak.py -q -s

# The opt-in graph tests too (long on 2 cores): the chaos run, the 49-quadcopter fleet's whole plan,
# the lockstep run with a killed station, formation 1, live add/remove, the multi-host end state
# and skew, and 20 interrupted runs.
test-long: setup
	@source tools/qf_env.sh && QF_CHAOS=1 QF_LONG=1 QF_INTERRUPT_RUNS=20 \
	  QF_SOAK_MINUTES=$${QF_SOAK_MINUTES:-10} \
	  python -m pytest test -q

lint: setup
	@source tools/qf_env.sh && ruff check src tools test examples && mypy

clean:
	rm -rf build install log .venv
