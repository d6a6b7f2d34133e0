"""Exceptions of qf_bag."""


class BagError(Exception):
    """Base of the errors raised while writing or reading a qf bag."""


class BagExistsError(BagError):
    """The bag folder (or the split to write) exists already; a recording never overwrites one."""


class BagTypeError(BagError):
    """A message type has no known definition, so it cannot be recorded or read."""


class NotABagError(BagError, ValueError):
    """The path is neither a bag folder nor an MCAP file."""


class BagInUseError(BagError):
    """A split of the bag is being written by a live recorder."""


class SplitIncompleteError(BagError):
    """An MCAP split has no usable summary: its writer did not finish it (a crash)."""
