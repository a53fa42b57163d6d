"""``python -m suspension_rig.cli`` (what ./rig runs): the same entry point as the ``rig`` script."""

import sys

from suspension_rig.cli import main

sys.exit(main())
