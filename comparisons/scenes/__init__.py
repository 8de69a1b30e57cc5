"""The scenes; importing this package registers every one of them."""

from comparisons.scenes import expansion, shear  # noqa: F401
