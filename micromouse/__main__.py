import sys

from micromouse.cli import main

sys.exit(main())
