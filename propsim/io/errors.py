"""The one exception type that command lines turn into a single line on stderr and exit status 2."""


class UserError(Exception):
    """Bad input from the user: a config, a file, an argument. The message says what and why."""
