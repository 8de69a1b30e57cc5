"""The scenes; importing this package registers every one of them."""

from comparisons.scenes import cell_relaxation, channel, channel_flow, expansion, shear  # noqa: F401
