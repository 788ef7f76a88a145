"""Layer 3: the one command-line interface, ``micromouse ...``. Nothing imports this package."""
