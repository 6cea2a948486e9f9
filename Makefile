# Entry points. Every target that can start ROS keeps discovery on loopback and
# uses a random domain, so nothing leaves this machine (the network rule: docs/ARCHITECTURE.md).
SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := help

export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
ifndef ROS_DOMAIN_ID
ROS_DOMAIN_ID := $(shell shuf -i 1-100 -n 1)
endif
export ROS_DOMAIN_ID
# Keep BLAS/torch from oversubscribing the two cores when several processes run.
export OMP_NUM_THREADS ?= 1

ENV := source scripts/env.sh
PYTEST_ARGS ?=

.PHONY: help bootstrap build lint test quick benchmarks clean

help:
	@echo 'make quick       bootstrap, then run the main job (see README)'
	@echo 'make test        bootstrap, build, lint, every test'
	@echo 'make benchmarks  speed and learning benchmarks (writes benchmarks/results/)'
	@echo 'make bootstrap   create .venv, install requirements.txt, colcon build'

bootstrap:
	@scripts/bootstrap

build: bootstrap

lint: bootstrap
	@$(ENV) && flake8 src test benchmarks conftest.py scripts/doc_tables.py && echo 'lint: ok'

# Tests without ROS run in parallel (pytest-xdist, PYTEST_WORKERS processes; the tests of one
# xdist_group, such as the Ray tests that share one local cluster, on one worker), then the ROS
# tests one at a time (they start node processes and time their replies). Exit status 5 of
# pytest (nothing selected, e.g. PYTEST_ARGS names a ROS-only file) counts as success. Each
# tier ends with its 15 slowest tests (the suite's time budget is 15 minutes on 2 cores).
PYTEST_WORKERS ?= 2

test: lint
	@$(ENV) && status=0; \
	python -m pytest -m 'not ros' -n $(PYTEST_WORKERS) --dist loadgroup --durations=15 $(PYTEST_ARGS) || \
	    { rc=$$?; [ $$rc -eq 5 ] || status=$$rc; }; \
	python -m pytest -m ros --durations=15 $(PYTEST_ARGS) || \
	    { rc=$$?; [ $$rc -eq 5 ] || status=$$rc; }; \
	exit $$status

quick: bootstrap
	@$(ENV) && scripts/quick

benchmarks: bootstrap
	@$(ENV) && for b in benchmarks/*.py; do python "$$b"; done

clean:
	rm -rf build install log
