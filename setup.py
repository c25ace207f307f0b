"""The package layout, which pyproject.toml cannot state alone: the packages under src/,
experiments/ shipped as ``lookaround.presets`` (``lookaround demo`` runs its demo.toml), and
the shipped networks' weights (lookaround/represent/weights/)."""

from setuptools import find_packages, setup

setup(
    packages=[*find_packages("src"), "lookaround.presets"],
    package_dir={"": "src", "lookaround.presets": "experiments"},
    package_data={
        "lookaround.presets": ["*.toml"],
        "lookaround.represent": ["weights/*.safetensors", "weights/*.json", "weights/*.md"],
    },
)
