"""Report sections; importing this package registers every one of them."""

from comparisons.studies import (cell_relaxation, channel, channel_flow, expansion, failures, shear,  # noqa: F401
                                 teaching)
