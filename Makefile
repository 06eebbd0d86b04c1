# formcert: `make demo` runs the main job on the shipped example, `make test` runs the checks.
# Both create .venv with the project's own dependencies; nothing needs to be installed by hand.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
EXAMPLE ?= examples/three_robots.yaml
CERTIFIED_EXAMPLE ?= examples/three_robots_certified.yaml
PYTEST_WORKERS ?= 2
# loadscope: a module's tests share one worker, so a module-scoped fixture (a certification, a check-composition
# run) is computed once, not once per worker

CHROMIUM ?= /usr/bin/chromium

.PHONY: demo test lint bench clean chromium

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(VENV)/.installed $@

demo: $(VENV)/.installed
	mkdir -p out
	$(BIN)/verify model $(EXAMPLE)
	$(BIN)/verify check-guards $(EXAMPLE)
	$(BIN)/verify derive $(EXAMPLE) --json out/claims.json
	@# the main job: exit 1 means some required relation is refuted or inconclusive (a finding, shown above)
	$(BIN)/verify check-composition $(EXAMPLE) --json out/composition.json --certificates out/certificates; \
	  echo "check-composition exit code $$? (0: composition certified, 1: see the table)"
	$(BIN)/verify simulate $(EXAMPLE) --plot out/three_robots.png --json out/simulation.json \
	  --trajectory out/trajectory.csv
	@# the whole check as one page: out/report/report.html (and report.md beside it)
	$(BIN)/verify report $(EXAMPLE) -o out/report; \
	  echo "verify report exit code $$? (0: composition certified); open out/report/report.html"
	@# the same formation under rules synthesized from the certificates: one certified run (run.verdict)
	$(BIN)/verify check-composition $(CERTIFIED_EXAMPLE) --no-switched --json out/composition_certified.json \
	  --certificates out/certificates_certified; echo "check-composition exit code $$?"
	$(BIN)/verify simulate $(CERTIFIED_EXAMPLE) --plot out/three_robots_certified.png --json out/simulation_certified.json
	@# the whole run, sampled: true state (alarms if the certified run fails) and EKF in the loop, beside it
	$(BIN)/verify montecarlo $(CERTIFIED_EXAMPLE) --run -n 200 --composition out/composition_certified.json \
	  --json out/montecarlo_run.json --plot out/montecarlo_run.png

lint: $(VENV)/.installed-test
	$(BIN)/ruff check .

# the browser test of `verify report` drives Debian's chromium through Playwright (no browser download)
chromium:
	@if [ ! -x $(CHROMIUM) ]; then \
	  echo "installing chromium (Debian package) for the browser test"; \
	  apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y chromium; \
	fi

test: lint chromium
	$(BIN)/python -m pytest -n $(PYTEST_WORKERS) --dist loadscope -q

bench: $(VENV)/.installed-test
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache build *.egg-info
