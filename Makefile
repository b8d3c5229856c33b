# The checked habits (run from the checkout, in the project's environment). `make -k gates` runs
# every gate even when one fails.
PYTHON ?= python

.PHONY: lint type layers test gates

lint:  # ruff: lint and formatting
	$(PYTHON) -m ruff check .
	$(PYTHON) -m ruff format --check .

type:  # mypy, configured in pyproject.toml
	$(PYTHON) -m mypy

layers:  # no import cycles, no imports up the layers
	$(PYTHON) tools/import_layers.py

test:  # the whole suite
	$(PYTHON) -m pytest -q

gates: lint type layers  # and the quality tests: complexity, module sizes (and the gates above once more)
	$(PYTHON) -m pytest -q tests/test_quality.py
