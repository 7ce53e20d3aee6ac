from setuptools import find_packages, setup

PACKAGE = "tentacle_model"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["config/*.yaml", "config/*.json"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/tentacle_model"]),
        ("share/tentacle_model", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="tentacle maintainers",
    maintainer_email="maintainers@tentacle.invalid",
    description="Hysteresis models, identification, thermal model and the physics-based virtual "
                "plant of the tentacle SMA stack.",
    license="Apache-2.0",
)
