# spas — the two commands of the README are `make demo` and `make test`.
# Everything else here is what those two need. The venv is built once and reused; it is
# rebuilt only when requirements.txt, setup.py or package.xml change.

PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.spas-installed

.PHONY: venv test lint unit demo clean-venv bench

$(STAMP): requirements.txt setup.py setup.cfg package.xml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.txt 2>&1 \
	  | grep -v "^WARNING: Location" || true
	@$(PY) -c "import rclpy, pybullet, pinocchio, filterpy, rosbags" 2>/dev/null \
	  || { echo "requirements did not install (see pip output above)"; exit 1; }
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e . 2>&1 \
	  | grep -v "^WARNING: Location" || true
	@$(PY) -c "import spas_control" || { echo "spas did not install"; exit 1; }
	@touch $(STAMP)

venv: $(STAMP)

lint: $(STAMP)
	$(VENV)/bin/ruff check .

test: $(STAMP) lint
	$(PY) -m pytest $(PYTEST_ARGS)

demo:
	@echo "make demo: not built yet. It will run the paper's control experiment (exp4) once the"
	@echo "closed loop (issue 4) and the launcher (issue 6) exist. Until then: make test."
	@exit 2

bench: $(STAMP)
	$(PY) -m bench.run $(BENCH_ARGS)

clean-venv:
	rm -rf $(VENV)
