"""In-tree plugins: each subpackage is declared as a `landing` entry point in pyproject.toml."""
