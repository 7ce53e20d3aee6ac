from setuptools import find_packages, setup

PACKAGE = "tentacle_experiments"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="tentacle maintainers",
    maintainer_email="maintainers@tentacle.invalid",
    description="Experiments of the tentacle SMA stack: runs, identification, the demo campaign, "
                "checks, "
                "and the tentacle command.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            # The project's commands (identify, evaluate-model, experiment, bag recover, ...) on a
            # ROS install.
            "tentacle = tentacle_experiments.cli:main",
        ],
    },
)
