# Two commands do all set-up on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python

.PHONY: demo test test-fast bench clean clean-cache chromium

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

demo: $(VENV)/.installed  ## the method on the bundled Kruk vehicle -> ./rotortune-demo/
	$(VENV)/bin/rotortune demo --vehicle kruk --out rotortune-demo

test: $(VENV)/.installed chromium  ## lint, type check, then the test suite (slow tests included)
	$(VENV)/bin/ruff check src tests benchmarks
	$(VENV)/bin/mypy
	OPENBLAS_NUM_THREADS=1 $(PY) -m pytest -q --durations=25  # small solves: BLAS threads only contend

test-fast: $(VENV)/.installed  ## the suite without the slow end-to-end tests
	OPENBLAS_NUM_THREADS=1 $(PY) -m pytest -q -m "not slow"

chromium:  ## headless Chromium for the report's browser test (Debian package; needs root)
	@if [ ! -x /usr/bin/chromium ] && command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ]; then \
	  echo "installing chromium (apt-get) for the report's browser test"; \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium \
	   >/dev/null) || echo "could not install chromium: the browser test will be skipped"; \
	fi

bench: $(VENV)/.installed  ## speed benchmarks, ratios against a reference measured in the same run
	$(PY) benchmarks/run.py

clean-cache:  ## numba's on-disk caches (stale after editing a compiled module another one calls)
	find src -name '*.nbi' -delete -o -name '*.nbc' -delete

clean: clean-cache
	rm -rf $(VENV) rotortune-demo .pytest_cache
