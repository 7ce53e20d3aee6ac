from setuptools import find_packages, setup

PACKAGE = "tentacle_control"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["config/*.yaml", "config/*.json"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/tentacle_control"]),
        ("share/tentacle_control", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="tentacle maintainers",
    maintainer_email="maintainers@tentacle.invalid",
    description="Control laws (PID with anti-windup), reference trajectories, tracking metrics "
                "and the controller nodes.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "bench_controller = tentacle_control.bench_controller:main",
            "bench_pid = tentacle_control.bench_pid:main",
            "bench_gs = tentacle_control.bench_gs:main",
            "bench_ffb = tentacle_control.bench_ffb:main",
            "reference_generator = tentacle_control.reference_generator:main",
            "axis_controller = tentacle_control.axis_controller:main",
            "axis_controllers = tentacle_control.axis_controller:composed_main",
            "preisach_server = tentacle_control.preisach_server:main",
            "program_player = tentacle_control.program_player:main",
            "self_sensing_estimator = tentacle_control.self_sensing_estimator:main",
        ],
    },
)
