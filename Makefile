# The two commands of the README: `make demo` and `make test`. Each does all of its own set-up.
# `make test-fast` is the edit loop: the same checks, the tests without Chromium and slow ones.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
# Exact versions, with hashes, of every Python package the venv gets: the server's, the tools' and
# the tests' (`make lock` writes it from pyproject.toml; tests/test_lock.py checks it matches).
LOCK   := requirements.lock
LOCK_COMPILE = $(BIN)/uv pip compile pyproject.toml --extra tools --extra test --universal \
	--python-version 3.11 --generate-hashes --quiet --custom-compile-command "make lock"
WEBSTAMP := web/node_modules/.installed-stamp
APT_UPDATED := /tmp/.arena-apt-updated

.PHONY: demo test test-fast setup python-deps kernels bytecode web-deps postgres redis chromium poppler lint format clean \
	lock lock-check docs

# The whole arena simulated on this machine, loopback only (`make demo DEMO_ARGS="--robots 4 --bots 2"`).
DEMO_ARGS ?=
demo: setup postgres
	$(BIN)/arena demo --data-dir .arena $(DEMO_ARGS)

test: setup postgres redis chromium poppler lint
	$(BIN)/python -m pytest

test-fast: setup postgres redis poppler lint
	$(BIN)/python -m pytest -m 'not slow and not browser'

setup: python-deps kernels bytecode web-deps

# The package's bytecode written once: where PYTHONDONTWRITEBYTECODE is set, every process compiled
# each module it imported from source again (45 ms of an `arena track` start, 0.36 s in all).
BYTECODE_STAMP := $(VENV)/.bytecode-stamp
bytecode: $(BYTECODE_STAMP)
$(BYTECODE_STAMP): $(STAMP) $(shell find arena -name '*.py')
	$(BIN)/python -m compileall -q arena
	touch $@

# The marker edge fit's kernels compiled ahead of time (arena/vision/edge_kernels_aot.py): every
# process, `arena track` above all, loads them without numba's JIT (about 1.3 s of CPU each).
KERNELS_STAMP := $(VENV)/.kernels-stamp
kernels: $(KERNELS_STAMP)
$(KERNELS_STAMP): $(STAMP) arena/vision/edge_kernels.py arena/vision/edge_kernels_aot.py
	$(BIN)/python -m arena.vision.edge_kernels_aot || \
		echo "the edge kernels were not compiled ahead of time: numba's JIT will at first use"
	touch $@

# A venv made before the rename may still hold this project as the distribution `arena` (a name
# PyPI gives another project) beside `arena-robots`: it is uninstalled, then ours installed again,
# since both put the `arena` command in bin/ and the old one's uninstall takes that file along.
python-deps: $(STAMP)
	@if $(BIN)/python -c 'import importlib.metadata as m; m.distribution("arena")' 2>/dev/null; then \
		echo "uninstalling the old distribution 'arena' (the project is arena-robots now)"; \
		$(BIN)/python -m pip uninstall --quiet --yes arena && \
		$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .; \
	fi
$(STAMP): pyproject.toml $(LOCK)
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 11))' || \
		{ echo "Python 3.11+ is required ($(PYTHON) is $$($(PYTHON) --version))"; exit 1; }
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet --require-hashes -r $(LOCK)
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $@

# Re-resolve the lock after editing pyproject.toml's requirements (pins that still fit are kept;
# `make lock UPGRADE=--upgrade` moves everything to the newest versions).
lock: python-deps
	$(LOCK_COMPILE) $(UPGRADE) -o $(LOCK)

# Asks the package index: fails when re-resolving would change the lock.
lock-check: python-deps
	cp $(LOCK) $(VENV)/lock-check.txt
	$(LOCK_COMPILE) -o $(VENV)/lock-check.txt
	diff -u $(LOCK) $(VENV)/lock-check.txt && echo "$(LOCK) is up to date"

web-deps: $(WEBSTAMP)
$(WEBSTAMP): web/package.json web/package-lock.json
	@command -v npm >/dev/null || { echo "npm (Node 20+) is required: apt-get install nodejs npm"; exit 1; }
	npm ci --prefix web --no-audit --no-fund
	touch $@

# Debian packages: installed when running as root, otherwise the exact command is printed.
define ensure_debian
	@if $(1); then :; \
	elif [ "$$(id -u)" = 0 ]; then \
		echo "installing Debian package(s): $(2)"; \
		[ -f $(APT_UPDATED) ] || { apt-get update -qq && touch $(APT_UPDATED); }; \
		DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(2) >/dev/null; \
	else \
		echo "missing: $(2). Run:  sudo apt-get install -y $(2)"; exit 1; \
	fi
endef

postgres:
	$(call ensure_debian,ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1,postgresql)

# The tests start their own redis-server on loopback (spectators over Redis), as they do PostgreSQL.
redis:
	$(call ensure_debian,command -v redis-server >/dev/null,redis-server)

chromium:
	$(call ensure_debian,command -v chromium >/dev/null,chromium)

poppler:
	$(call ensure_debian,command -v pdftoppm >/dev/null,poppler-utils)

# Python: ruff and mypy; the pages: ESLint and TypeScript's checker over their JSDoc types
# (web/eslint.config.js, web/tsconfig.json; both npm devDependencies, hence web-deps).
lint: python-deps web-deps
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy
	cd web && node_modules/.bin/eslint --max-warnings 0 .
	cd web && node_modules/.bin/tsc -p tsconfig.json && node_modules/.bin/tsc -p test/tsconfig.json

# The configuration reference in docs/configuration.md, made from arena/config/types.py.
docs: python-deps
	$(BIN)/python -m arena.config.docs

format: python-deps
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) web/node_modules .pytest_cache
