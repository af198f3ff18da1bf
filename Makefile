PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
VPY := $(VENV)/bin/python
VPIP := $(VENV)/bin/pip
STAMP := $(VENV)/.stamp
PYTEST_ARGS ?=
TEST_WORKERS ?= 2

.PHONY: venv test figures runs rollouts insertion-runs bench clean distclean

$(STAMP): environment.txt pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VPIP) install --upgrade pip
	$(VPIP) install -r environment.txt
	# jupyter-events' jsonschema[format-nongpl] pulls in rfc3987-syntax, which jsonschema
	# imports when present and which compiles its Lark grammars at import: 2.5 s in every
	# process that imports jsonschema (each kernel, each CLI subprocess). admlib checks no
	# string formats; without it jsonschema skips the IRI formats and pip check is clean.
	$(VPIP) uninstall -y -q rfc3987-syntax lark
	$(VPIP) install --no-deps -e .
	$(VPY) -m ipykernel install --sys-prefix --name python3
	touch $@

venv: $(STAMP)

lint: $(STAMP)
	$(VENV)/bin/ruff check admlib tests benchmarks examples notebooks

test: $(STAMP)
	MPLBACKEND=Agg $(VPY) -m pytest -n $(TEST_WORKERS) --dist loadgroup $(PYTEST_ARGS)

figures: $(STAMP)
	$(VPY) -m admlib figures $(if $(RECOMPUTE),--recompute,)

book: $(STAMP)
	$(VPY) -m admlib book

runs: $(STAMP)
	$(VPY) -m admlib runs

rollouts: $(STAMP)
	$(VPY) -m admlib rollouts $(if $(WORKERS),--workers $(WORKERS),) $(ROLLOUT_ARGS)

insertion-runs: $(STAMP)
	$(VPY) -m admlib insertion-runs $(if $(WORKERS),--workers $(WORKERS),) $(INSERTION_ARGS)

bench: $(STAMP)
	@set -e; for f in benchmarks/bench_*.py; do \
		[ -e "$$f" ] || continue; \
		echo "== $$f"; \
		$(VPY) "$$f"; \
	done

clean:
	rm -rf build/ dist/ .pytest_cache/ .hypothesis/ *.egg-info
	find . -path ./$(VENV) -prune -o -type d \( -name __pycache__ -o -name .ipynb_checkpoints \) -print -exec rm -rf {} +

distclean: clean
	rm -rf $(VENV)
