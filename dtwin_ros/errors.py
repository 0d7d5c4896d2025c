"""The one exception type that the command line turns into a one-line error and a non-zero exit."""


class DtwinError(Exception):
    """A user-facing error: bad input, an impossible parameter, a missing topic.

    The message must name the file, topic, column or key at fault, in one line.
    """
