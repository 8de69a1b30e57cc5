"""The scenes; importing this package registers every one of them."""

from comparisons.scenes import bretherton, cell_relaxation, channel, channel_flow, expansion, shear  # noqa: F401
