# The two commands a fresh machine needs; both build .venv first when it is missing or stale.
.PHONY: demo test venv bench c-tools

venv:
	@scripts/venv.sh

demo: venv
	.venv/bin/micromouse demo
	.venv/bin/micromouse loop

# the C MCU library's tools: installed under CI=true when missing (scripts/c_tools.sh)
c-tools:
	@scripts/c_tools.sh

test: venv c-tools
	.venv/bin/python -m pytest -q

bench: venv
	.venv/bin/python bench/run_all.py
