"""Report sections; importing this package registers every one of them."""

from comparisons.studies import (  # noqa: F401
    channel, channel_flow, expansion, failures, readings, relaxation, shear, teaching,
)
