# spas — the two commands of the README are `make demo` and `make test`.
# Everything else here is what those two need. The venv is built once and reused; it is
# rebuilt only when requirements.txt, setup.py or package.xml change.

PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.spas-installed

.PHONY: venv test lint unit demo gif experiments clean-venv bench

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

# Byte-compile the project once: the suite starts ~200 interpreters (nodes, tools), and with
# PYTHONDONTWRITEBYTECODE set each would compile every module it imports again.
test: $(STAMP) lint
	@$(PY) -m compileall -q -j 0 spas_control spas_msgs_py spas_sim spas_description spas_node \
	  bench test > /dev/null
	$(PY) -m pytest $(PYTEST_ARGS)

# The paper's control experiment (Table III, exp. 4) in lockstep, in the default layout, with
# the visualizer on (a consumer only: the run and its row are the same without it), recorded
# under runs/demo; prints our exp4 row beside the paper's and renders the run to exp4.gif.
DEMO := runs/demo
demo: $(STAMP)
	@rm -rf $(DEMO)
	$(VENV)/bin/spas-launch exp4 --lockstep --run-dir $(DEMO)/run --bag $(DEMO)/exp4 \
	  --set visualizer.enabled=true
	@$(VENV)/bin/spas-analyze $(DEMO)/exp4 --plots $(DEMO) --out $(DEMO) --no-progress \
	  --video $(DEMO)/exp4.gif | sed -n '/^| Exp/,/^$$/p'
	@echo "bag: $(DEMO)/exp4, video: $(DEMO)/exp4.gif"

# The README's GIF (docs/exp4.gif): the demo's run, recorded under runs/gif, rendered.
GIF := runs/gif
gif: $(STAMP)
	@rm -rf $(GIF)
	$(VENV)/bin/spas-launch exp4 --lockstep --run-dir $(GIF)/run --bag $(GIF)/exp4 \
	  --set visualizer.enabled=true
	$(VENV)/bin/spas-analyze $(GIF)/exp4 --no-progress --video docs/exp4.gif > /dev/null

# All of Table III (exp1-exp4) and the grasp run of Fig. 9, recorded under runs/experiments.
EXPERIMENTS := runs/experiments
experiments: $(STAMP)
	@rm -rf $(EXPERIMENTS)
	@set -- exp1 exp2 exp3 exp4 grasp; i=0; for e in "$$@"; do i=$$((i + 1)); \
	  echo "[$$i/$$#] $$e"; \
	  $(VENV)/bin/spas-launch $$e --lockstep --run-dir $(EXPERIMENTS)/runs/$$e \
	    --bag $(EXPERIMENTS)/$$e || exit 1; done
	$(VENV)/bin/spas-analyze $(EXPERIMENTS)/exp1 $(EXPERIMENTS)/exp2 $(EXPERIMENTS)/exp3 \
	  $(EXPERIMENTS)/exp4 $(EXPERIMENTS)/grasp --plots $(EXPERIMENTS) --out $(EXPERIMENTS)
	@echo "report: $(EXPERIMENTS)/report.md, figures: $(EXPERIMENTS)/*_fig10.png, grasp_fig9.png"

# Benchmarks (not part of make test): bench/README.md. BENCH_ARGS=--quick: smoke run.
bench: $(STAMP)
	$(PY) -m bench.run $(BENCH_ARGS)

clean-venv:
	rm -rf $(VENV)
