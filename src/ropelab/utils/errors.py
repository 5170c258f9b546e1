"""The one exception type for bad user input.

Anything a user can fix (a wrong path, a bad count, a mismatched config) raises `UserError`;
the CLI prints its message as one line on stderr and exits with code 2. Bugs stay tracebacks.
"""


class UserError(Exception):
    """Bad input that the user can fix; the CLI turns it into one stderr line and exit code 2."""
