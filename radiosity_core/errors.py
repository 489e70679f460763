"""The package's own error type: invalid input raises it, naming the face or vertex and the cause."""


class RadiosityError(ValueError):
    """Invalid scene input or settings. The message names what is wrong and where."""


class Cancelled(RadiosityError):
    """The setup of a solve was cancelled by its progress callback (there is no result yet)."""
