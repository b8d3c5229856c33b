# pre-commit install    # then every commit runs these; `make gates` runs the same and the quality tests
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.7  # the ruff of the dev environment
    hooks:
      - id: ruff-check
      - id: ruff-format
        args: [--check]
  # mypy and the import layers see the whole tree, not the staged files: run them from the
  # project's own environment (activate it first), with its configuration in pyproject.toml
  - repo: local
    hooks:
      - id: mypy
        name: mypy
        entry: python -m mypy
        language: system
        types: [python]
        pass_filenames: false
      - id: import-layers
        name: import layers (no cycles, no upward imports)
        entry: python tools/import_layers.py
        language: system
        types: [python]
        pass_filenames: false
