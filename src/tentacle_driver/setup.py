from setuptools import find_packages, setup

PACKAGE = "tentacle_driver"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/tentacle_driver"]),
        ("share/tentacle_driver", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="tentacle maintainers",
    maintainer_email="maintainers@tentacle.invalid",
    description="Drivers of the tentacle SMA hardware: the mock driver with the virtual plant "
                "inside the serial driver for the Teensy firmware, and the virtual serial device "
                "that runs the firmware's core.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "mock_driver = tentacle_driver.mock_driver:main",
            "serial_driver = tentacle_driver.serial_driver:main",
            "virtual_device = tentacle_driver.virtual_device:main",
        ],
    },
)
