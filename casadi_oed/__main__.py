"""``python -m casadi_oed demo ...``: the ``casadi-oed`` command without the console script.

The command lives in :mod:`casadi_oed.demo.cli`; this module only starts it, so
no library module imports the demo.
"""

import sys

from casadi_oed.demo.cli import main

if __name__ == "__main__":
    sys.exit(main())
