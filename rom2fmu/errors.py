"""The one exception type the command line turns into a clean message and exit code 2.

Library code never names command-line flags: an option is named by its keyword followed by
``=`` (``inflow=``, ``material=``, ``default_outlets=``), the way a Python caller types it,
and the error's ``option`` attribute holds the keyword at fault (or ``None``). A front end
with other names (the CLI's ``--inflow``) rewrites every such keyword with ``for_front_end``.
Standard library only: an FMU carries this module.
"""
from __future__ import annotations

import re
from collections.abc import Mapping


class InputError(Exception):
    """Bad input that the user can fix: one line naming the file, the item and the fix.

    Raised anywhere in the pipeline; ``rom2fmu.cli`` prints ``rom2fmu: error: <message>``
    and exits with status 2, without a traceback.

    Attributes:
        option: the keyword of the option at fault (``"inflow"``), when an option is.
    """

    def __init__(self, message: str, option: str | None = None) -> None:
        super().__init__(message)
        self.option = option

    def for_front_end(self, names: Mapping[str, str]) -> str:
        """The message with each ``keyword=`` of ``names`` replaced by its front-end name
        (see ``with_front_end_names``)."""
        return with_front_end_names(str(self), names)


def with_front_end_names(text: str, names: Mapping[str, str]) -> str:
    """``text`` (an error or warning) with each ``keyword=`` of ``names`` replaced by its name.

    ``names`` maps keyword -> name (``{"inflow": "--inflow"}``); a keyword followed by a
    value (``cycles=0``) becomes ``--cycles 0``, one followed by punctuation or a space
    (``give inflow=,``) just ``--inflow``, a switch (``force=True``) just ``--force``.
    """
    for keyword, name in names.items():
        text = re.sub(rf"(?<![\w.-]){re.escape(keyword)}=True\b", name, text)  # a switch: the flag alone
        text = re.sub(rf"(?<![\w.-]){re.escape(keyword)}=(?=(\S?))",
                      lambda m, name=name: name + (" " if m[1] and m[1] not in ",;:)" else ""),
                      text)
    return text
