# The two commands of the README: `make demo` (main job) and `make test` (the test suite).
# Both set everything up first (Debian packages for headless rendering, .venv).
PY := .venv/bin/python
DEMO_OUT ?= demo

.PHONY: setup demo test test-slow bench quick paper clean lock

setup:
	@bash scripts/setup.sh

demo: setup
	$(PY) -m ropelab reproduce --profile demo --out $(DEMO_OUT)

test: setup
	$(PY) -m pytest -q

test-slow: setup
	@command -v chromium >/dev/null || (apt-get update -qq && apt-get install -y -qq chromium)
	$(PY) -m pytest -q -m "slow or not slow"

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
