# mowfleet: `make run` starts the whole system on one machine, `make test` runs the whole suite.
# Both install what they need first (Python venv from the lock file, the frontend build, Chromium for tests).

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
FRONTEND_STAMP := frontend/dist/index.html

.PHONY: run test lint bench venv frontend browser proxy migrate clean

venv: $(STAMP)

$(STAMP): pyproject.toml requirements.lock
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --disable-pip-version-check -r requirements.lock
	$(BIN)/pip install -q --disable-pip-version-check --no-deps -e .
	touch $(STAMP)

frontend: $(FRONTEND_STAMP)

$(FRONTEND_STAMP): $(shell find frontend -path frontend/node_modules -prune -o -path frontend/dist -prune -o -type f -print 2>/dev/null)
	@if [ -f frontend/package.json ]; then \
		cd frontend && npm ci --no-audit --no-fund --loglevel=error && npm run build; \
	fi

# Debian's Chromium for the browser tests (a browser that downloads itself cannot work here).
browser:
	@command -v chromium >/dev/null 2>&1 || { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; }

# Debian's nginx: the reverse proxy in front of several backends in the failover tests (never started as a
# service here; each test runs its own on a free port).
proxy:
	@command -v nginx >/dev/null 2>&1 || { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq nginx >/dev/null; }

migrate: venv
	$(BIN)/mowfleet db upgrade

run: venv frontend
	$(BIN)/mowfleet serve

# ruff's formatting and rules on everything; mypy on backend, onboard_agent and protocol (settings in pyproject.toml's [tool.mypy])
lint: venv
	$(BIN)/ruff format --check backend onboard_agent protocol tests bench migrations
	$(BIN)/ruff check backend onboard_agent protocol tests bench migrations
	$(BIN)/mypy

# pytest's own settings (pyproject.toml) run the suite in three worker processes (pytest-xdist, `-n 3`);
# `-n 0` runs it in one.
test: lint frontend browser proxy
	$(BIN)/python -m pytest

bench: venv frontend browser
	@for b in bench/bench_*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) frontend/node_modules frontend/dist
