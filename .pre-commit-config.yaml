# pre-commit install: ruff lints and formats every commit (the versions CI installs
# come from the test extra; keep rev near them).
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.7
    hooks:
      - id: ruff
      - id: ruff-format
  - repo: local
    hooks:
      - id: mypy
        name: mypy tunnel_jax
        entry: mypy tunnel_jax
        language: system
        pass_filenames: false
        types: [python]
