"""Report sections; importing this package registers every one of them."""

from comparisons.studies import channel, channel_flow, expansion, failures, relaxation, shear, teaching  # noqa: F401
