# Each target installs what it needs into .venv on first use: the exact versions of requirements.lock
# (with their hashes), then flexbase itself (editable). Any CPython 3.10-3.14: make PYTHON=python3.13 test
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LOCK := requirements.lock

.PHONY: test lint docs browser three-bundle reproduce bench lock wheel clean

# --- set-up ---------------------------------------------------------------------------------------------

# uv installs the lock (pip takes minutes for it): first uv itself, at the lock's version and hashes, with the
# venv's own pip; then the lock with uv; then flexbase, built by the lock's setuptools.
$(STAMP): $(LOCK) pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found (flexbase needs Python 3.10-3.14; make PYTHON=...)"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	awk '/^[^ #]/ { uv = /^uv==/ } uv' $(LOCK) > $(VENV)/uv-requirement.txt
	$(BIN)/pip install --quiet --require-hashes --no-deps -r $(VENV)/uv-requirement.txt
	$(BIN)/uv pip install --quiet --python $(BIN)/python --require-hashes -r $(LOCK)
	$(BIN)/uv pip install --quiet --python $(BIN)/python --no-deps --no-build-isolation -e .
	$(BIN)/python -m flexbase._precompile paper-slow xarm7-mount-line   # first runs in seconds: compiled once, cached
	touch $(STAMP)

# Regenerate the lock after changing a dependency in pyproject.toml (DEVELOPING.md): every Python of
# requires-python, every extra, hashes; versions already in the lock are kept where the ranges allow.
lock: | $(STAMP)
	$(BIN)/uv pip compile pyproject.toml --universal --python-version 3.10 --all-extras --generate-hashes \
		--quiet -o $(LOCK)

# The wheel, with the shipped scenarios' compiled code for the portable CPU target (tools/flexbase_build.py)
wheel: $(STAMP)
	$(BIN)/python -m pip wheel --no-deps --no-build-isolation --wheel-dir dist .

# --- checks ---------------------------------------------------------------------------------------------

lint: $(STAMP)
	$(BIN)/ruff check .

# -n auto: one pytest worker per CPU (pytest-xdist); the simulations are single-threaded.  The browser tests
# (tests/results/test_view.py) are skipped, with one line saying so, where no Chromium is installed: `make browser`.
test: lint
	$(BIN)/python -m pytest -q -n auto

docs: $(STAMP)
	$(BIN)/python -m sphinx -W --keep-going -q -b html -d docs/_build/doctrees docs docs/_build/html
	$(BIN)/python -m sphinx -W --keep-going -q -b doctest -d docs/_build/doctrees docs docs/_build/doctest
	@echo "docs: docs/_build/html/index.html"

# --- browser and viewer assets --------------------------------------------------------------------------

# Headless Chromium and its driver for tests/results/test_view.py: Debian's packages (apt, as root; elsewhere install
# Chromium or Chrome and a matching chromedriver on PATH).  Nothing to do where they are installed.
browser:
	@command -v chromedriver >/dev/null && { command -v chromium || command -v google-chrome; } >/dev/null || { \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver; \
	  else echo "make browser: install Chromium (or Chrome) and chromedriver, e.g. sudo apt-get install chromium chromium-driver"; exit 1; fi; }

# Regenerates the vendored src/flexbase/data/viewer/three.min.js (three.js + OrbitControls, one minified script
# that sets window.THREE) from the npm registry; needs node and npm. Not run by the other targets.
THREE_VERSION := 0.187.0
ESBUILD_VERSION := 0.28.2
three-bundle:
	rm -rf build/three-bundle && mkdir -p build/three-bundle
	cp src/flexbase/data/viewer/bundle-entry.js build/three-bundle/
	cd build/three-bundle && npm init -y >/dev/null && npm install --silent three@$(THREE_VERSION) esbuild@$(ESBUILD_VERSION) \
	  && npx esbuild bundle-entry.js --bundle --minify --format=iife --legal-comments=none \
	     --banner:js='/* three.js $(THREE_VERSION) with OrbitControls (MIT License, see three-LICENSE); written by make three-bundle */' \
	     --outfile=three.min.js \
	  && cp node_modules/three/LICENSE three-LICENSE
	cp build/three-bundle/three.min.js build/three-bundle/three-LICENSE src/flexbase/data/viewer/

# --- results --------------------------------------------------------------------------------------------

reproduce: $(STAMP)
	$(BIN)/flexbase reproduce --out results
	mkdir -p docs && cp results/paper-fast/pinv-vs/figure.png docs/paper-fast-pinv-vs.png
	cp results/panda-mount-waypoints/pinv-bvs-sd-zvd/figure.png docs/real-panda-mount-waypoints.png

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_core.py

clean:
	rm -rf $(VENV) results docs/_build dist build src/flexbase/_compiled
