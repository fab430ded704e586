# The two commands of the README:
#   make report   render every scene in scenes/ (preview quality) and write reports/latest/index.html
#   make test     run the test suite
# Both set up what they need first (tools/bootstrap.sh: .venv, packages, libLLVM, chromium for tests).

PY := .venv/bin/python
QUALITY ?= preview
OUT ?= reports/latest

.PHONY: report test test-slow bench setup clean

report:
	@tools/bootstrap.sh run
	$(PY) -m compare run scenes --quality $(QUALITY) --out $(OUT)

test:
	@tools/bootstrap.sh test
	$(PY) -m pytest -q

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
