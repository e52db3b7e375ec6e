# pre-commit hooks: `pip install -e ".[dev]" && pre-commit install`.
# Local hooks run the ruff and mypy pinned in pyproject's "test" extra, so the hooks,
# .ci/lint and every developer agree on one version and nothing is fetched at commit time.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: ruff check --fix
        language: system
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format
        entry: ruff format
        language: system
        types_or: [python, pyi]
      - id: mypy
        name: mypy
        # mypy checks the files listed in [tool.mypy], not only the staged ones.
        entry: mypy
        language: system
        types_or: [python, pyi]
        pass_filenames: false
