"""The scenes; importing this package registers every one of them."""

from comparisons.scenes import channel, channel_flow, expansion, shear  # noqa: F401
