"""Exceptions of qf_bag."""


class BagError(Exception):
    """Base of the errors raised while writing or reading a qf bag."""


class BagExistsError(BagError):
    """The bag folder exists already; a recording never overwrites one."""


class BagTypeError(BagError):
    """A message type has no known definition, so it cannot be recorded or read."""
