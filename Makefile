# The two commands of the README: `make demo` (main job) and `make test` (the test suite).
# Both set everything up first (Debian packages for headless rendering, .venv).
PY := .venv/bin/python
DEMO_OUT ?= demo
# The tests run one per core (each sets OMP_NUM_THREADS=1), up to 4 workers (pytest-xdist);
# --dist loadscope keeps a module's tests on one worker, so a module fixture is built once.
# TEST_WORKERS=0 runs them in this process. --durations=25: the slowest tests, every run.
TEST_WORKERS ?= $(shell n=$$(nproc 2>/dev/null || echo 1); [ $$n -gt 4 ] && n=4; echo $$n)
PYTEST := $(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadscope --durations=25

.PHONY: setup demo test test-slow bench quick paper clean lock

setup:
	@bash scripts/setup.sh

demo: setup
	$(PY) -m ropelab reproduce --profile demo --out $(DEMO_OUT)

# lint-imports: the layers contract of pyproject.toml (docs/architecture.md), then the tests.
test: setup
	.venv/bin/lint-imports
	$(PYTEST)

test-slow: setup
	@command -v chromium >/dev/null || (apt-get update -qq && apt-get install -y -qq chromium)
	$(PYTEST) -m "slow or not slow"

quick: setup
	$(PY) -m ropelab reproduce --profile quick --out study-quick

bench: setup
	$(PY) bench/bench_collect.py && $(PY) bench/bench_read.py && \
	$(PY) bench/bench_train.py && $(PY) bench/bench_plan.py

# Regenerate requirements.lock from pyproject.toml's ranges and requirements.in's pins (a
# deliberate commit: re-measure what the new versions change).
lock: setup
	.venv/bin/python -m pip install -q pip-tools==7.7.0
	.venv/bin/pip-compile -q --extra test --generate-hashes --allow-unsafe --strip-extras \
	  --no-emit-index-url --no-emit-find-links -o requirements.lock pyproject.toml requirements.in

clean:
	rm -rf .venv .pytest_cache
