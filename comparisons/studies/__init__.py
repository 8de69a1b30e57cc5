"""Report sections; importing this package registers every one of them."""

from comparisons.studies import (  # noqa: F401
    blocking, bretherton, cell_relaxation, channel, channel_flow, converged, drive, expansion, failures, membrane,
    readings, relaxation, shear, teaching,
)
