"""The one exception type the command line turns into a clean message and exit code 2."""


class InputError(Exception):
    """Bad input that the user can fix: the message names the file, the item and the fix.

    Raised anywhere in the pipeline; ``rom2fmu.cli`` prints ``rom2fmu: error: <message>``
    and exits with status 2, without a traceback.
    """
