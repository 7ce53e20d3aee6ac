from setuptools import find_packages, setup

PACKAGE = "tentacle_bag"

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
    description="rosbag2/MCAP bags of the tentacle SMA stack: the recorder node, writing, "
                "reading, recovery, table import.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "recorder = tentacle_bag.recorder:main",
        ],
    },
)
