# pre-commit hooks: `pip install -e '.[dev]' && pre-commit install`.
# The hooks call the tools installed with the project, so they apply exactly the
# rules of pyproject.toml ([tool.ruff], [tool.mypy]) that CI applies.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check (the rules of pyproject.toml)
        entry: ruff check
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format --check
        entry: ruff format --check
        language: system
        types: [python]
      - id: mypy
        name: mypy (src/buvc, configured in pyproject.toml)
        entry: mypy
        language: system
        pass_filenames: false
        files: ^src/buvc/.*\.py$
