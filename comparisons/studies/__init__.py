"""Report sections; importing this package registers every one of them."""

from comparisons.studies import expansion, shear  # noqa: F401
