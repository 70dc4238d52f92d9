"""`python -m cli ARGS` = `nomo ARGS`."""
import sys

from cli.main import main

sys.exit(main())
