"""``python -m vo_gym.cli``: the ``vo-gym`` command."""

import sys

from vo_gym.cli import main

sys.exit(main())
