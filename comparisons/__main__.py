"""``python -m comparisons``: the ``pvcell`` command (:mod:`comparisons.launch`)."""

import sys

from comparisons.launch import main

sys.exit(main())
