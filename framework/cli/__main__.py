"""``python -m immunav.framework.cli``: the same as the ``immunav`` command."""

import sys

from . import main

sys.exit(main())
