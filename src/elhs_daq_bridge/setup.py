from glob import glob

from setuptools import find_packages, setup

package_name = "elhs_daq_bridge"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml") + glob("config/*.dbc")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="elhs bench maintainers",
    maintainer_email="maintainers@elhs-bench.org",
    description="ROS 2 bridge between the elhs bench acquisition (CAN) and elhs_msgs.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "daq_bridge = elhs_daq_bridge.bridge_node:main",
            "bench_emulator = elhs_daq_bridge.emulator:main",
        ],
    },
)
