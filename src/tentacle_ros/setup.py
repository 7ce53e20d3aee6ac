from setuptools import find_packages, setup

PACKAGE = "tentacle_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/tentacle_ros"]),
        ("share/tentacle_ros", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="tentacle maintainers",
    maintainer_email="maintainers@tentacle.invalid",
    description="The ROS side every tentacle node shares: QoS profiles, parameter declaration, "
                "diagnostics, spin.",
    license="Apache-2.0",
)
