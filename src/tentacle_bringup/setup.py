from glob import glob

from setuptools import find_packages, setup

PACKAGE = "tentacle_bringup"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/tentacle_bringup"]),
        ("share/tentacle_bringup", ["package.xml"]),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/layouts", glob("layouts/*")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="tentacle maintainers",
    maintainer_email="maintainers@tentacle.invalid",
    description="Launch files, parameter files and node graphs of the tentacle SMA stack, and "
                "their process starter.",
    license="Apache-2.0",
)
