"""The one exception type for errors a user can cause (bad world file, bad map, bad message)."""


class SemcovError(Exception):
    """A user-facing error whose message names the offending field or byte and what was expected.

    The CLI prints the message and exits with status 2, without a traceback.
    """
