# motionlap: make venv | test | demo | bench | docs | clean
#   make test PYTEST_ARGS='-k bvh -x'     pass options to pytest
#   make venv EXTRAS=all PYTHON=python3   (re-run: rm .venv/.stamp, or make -B venv)

PYTHON ?= python3
EXTRAS ?= all
PYTEST_ARGS ?=
VENV := .venv
PY := $(VENV)/bin/python

.PHONY: venv test demo bench docs clean

venv: $(VENV)/.stamp

# Re-run when the dependencies or the bootstrap script change.
$(VENV)/.stamp: pyproject.toml scripts/bootstrap.sh
	PYTHON='$(PYTHON)' MOTIONLAP_EXTRAS='$(EXTRAS)' bash scripts/bootstrap.sh
	@touch $@

# pytest exit 5 (no tests collected) is a failure here, not a silent success.
test: venv
	@$(PY) -m pytest -q $(PYTEST_ARGS); rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests (exit 5): failing" >&2; fi; \
	exit $$rc

demo: venv
	$(VENV)/bin/motionlap demo

bench: venv
	@mkdir -p out
	$(VENV)/bin/motionlap bench --viewer --skin --peers --batch --characters --json out/bench.json

# The API reference from the docstrings (Sphinx + numpydoc), warnings as errors.
docs: venv
	$(PY) -m sphinx -E -q -W --keep-going -b html docs/api out/docs
	@echo "make docs: out/docs/index.html"

clean:
	rm -rf $(VENV) out build .pytest_cache *.egg-info docs/api/generated
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
