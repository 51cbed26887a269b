"""Check an FMU the way masters will see it: fmpy's model-description validation."""
from __future__ import annotations

import os

from fmpy.validation import validate_fmu


def validation_problems(path: str | os.PathLike[str]) -> list[str]:
    """Problems fmpy finds in the FMU's model description (empty list: none)."""
    return list(validate_fmu(str(path)))
