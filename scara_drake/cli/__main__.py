"""``python -m scara_drake.cli <command> [options]``: the same as ``scara-drake``.

Worker processes never re-run a package's ``__main__`` (multiprocessing skips
``*.__main__``), so this module runs :func:`main` unguarded.
"""

import sys

from . import main

sys.exit(main())
