# The two commands a fresh machine needs; both build .venv first when it is missing or stale.
.PHONY: demo test venv bench

venv:
	@scripts/venv.sh

demo: venv
	.venv/bin/micromouse demo

test: venv
	.venv/bin/python -m pytest -q

bench: venv
	.venv/bin/python bench/run_all.py
