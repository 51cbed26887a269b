"""What pyproject.toml cannot say: the project's top-level ``fmu_templates/`` folder (the slave
module and the C sources copied into every FMU) is shipped inside the package as
``rom2fmu/fmu_templates/``, so a normal ``pip install .`` carries it; rom2fmu.fmu.packaging looks
there first and beside the package (source tree, editable install) second. Everything else is in
pyproject.toml."""
from setuptools import find_packages, setup

setup(
    packages=find_packages(include=["rom2fmu", "rom2fmu.*"]) + ["rom2fmu.fmu_templates"],
    package_dir={"rom2fmu.fmu_templates": "fmu_templates"},
    package_data={"rom2fmu.fmu_templates": ["*.c", "*.h"]},
)
