# The two commands of the README: `make demo` and `make test`. Both set everything up first.
SHELL := /bin/bash
ENV := source scripts/env.sh &&

.PHONY: setup lint demo test test-fast bench fixtures docs clean

setup:
	@bash scripts/setup.sh

demo: setup
	@$(ENV) bash scripts/demo.sh

lint: setup
	@$(ENV) ruff check .

test: setup lint
	@$(ENV) bash scripts/test.sh $(PYTEST_ARGS)

# The tests that start no ROS process (the core, the ROS-free CLI, MCAP files): for iteration.
test-fast: setup lint
	@$(ENV) python -m pytest test -m "not ros" -n 2 --durations=10 $(PYTEST_ARGS)

bench: setup
	@$(ENV) torque-control bench --json docs/benchmarks.json

fixtures: setup
	@$(ENV) python test/fixtures/regenerate.py

docs: setup
	@$(ENV) python -m torque_control.laws._catalog > docs/controllers.md
	@$(ENV) python -m torque_control_runs.parameters_doc > docs/parameters.md
	@$(ENV) python test/unit/saturation_claims.py > docs/saturation.md.tmp && mv docs/saturation.md.tmp docs/saturation.md
	@$(ENV) python test/unit/claims.py > docs/claims.md.tmp && mv docs/claims.md.tmp docs/claims.md

clean:
	rm -rf build install log .venv .pytest_cache
