"""Small maze texts shared by several test files."""

# A 4x4 maze with a corridor start and a centre 2x2 goal whose centre post is bare.
CLEAN = """\
o---o---o---o---o
|               |
o   o---o---o   o
|   |       |   |
o   o   o   o   o
|   |       |   |
o   o---o   o   o
| S |           |
o---o---o---o---o
"""
