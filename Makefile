# The two commands of the README:
#   make report   render every scene in scenes/ (preview quality) and write reports/latest/index.html
#   make test     check the code (ruff, mypy: configured in pyproject.toml) and run the test suite
# Both set up what they need first (tools/bootstrap.sh: .venv, packages, libLLVM, chromium for tests).
# make test fails when libLLVM or chromium is missing after that (their tests would only skip); a
# deliberately reduced run names what it may go without, and those tests then skip:
#   make test LIGHTGAP_ALLOW_MISSING=chromium    (a comma list of: chromium, llvm; or all)
#   make test LIGHTGAP_REDUCED=1                 (the same as LIGHTGAP_ALLOW_MISSING=all)

PY := .venv/bin/python
QUALITY ?= preview
OUT ?= reports/latest

.PHONY: report test lint test-slow bench setup clean

export LIGHTGAP_REDUCED LIGHTGAP_ALLOW_MISSING

report:
	@tools/bootstrap.sh run
	$(PY) -m compare run scenes --quality $(QUALITY) --out $(OUT)

test:
	@tools/bootstrap.sh test
	$(PY) -m ruff check compare
	$(PY) -m mypy
	$(PY) -m pytest -q

lint:
	@tools/bootstrap.sh test
	$(PY) -m ruff check compare
	$(PY) -m mypy

test-slow:
	@tools/bootstrap.sh test
	$(PY) -m pytest -q -m slow

bench:
	@tools/bootstrap.sh run
	@for b in bench/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

setup:
	@tools/bootstrap.sh test

clean:
	rm -rf reports/latest .pytest_cache
