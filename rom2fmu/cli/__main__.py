"""``python -m rom2fmu.cli``: the same as the ``rom2fmu`` command."""
import sys

from rom2fmu.cli import main

sys.exit(main())
