from setuptools import find_packages, setup

package_name = "elhs_core"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={package_name: ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["numpy", "scipy", "PyYAML"],
    zip_safe=False,
    maintainer="elhs bench maintainers",
    maintainer_email="maintainers@elhs-bench.org",
    description="ROS-free core of the electro-hydraulic servo bench (no rclpy).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [],
    },
)
