"""Exceptions of qf_analysis.

Reading a bag raises :class:`qf_bag.errors.BagError`; the analysis turns it into
:class:`InputError` for its callers.
"""


class AnalysisError(Exception):
    """Base of the errors raised by the analysis."""


class InputError(AnalysisError):
    """The input is not an analysable qf bag."""
