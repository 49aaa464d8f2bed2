from setuptools import find_packages, setup

package_name = "elhs_lab"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={package_name: ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=[
        "elhs_core",
        "numpy",
        "scipy",
        "matplotlib",
        "PyYAML",
        "mcap",
        "rosbags",
        "distributed",
    ],
    zip_safe=False,
    maintainer="elhs bench maintainers",
    maintainer_email="maintainers@elhs-bench.org",
    description="ROS-free lab tooling of the elhs bench suite: experiments, tuning, "
    "comparison, figures, the offline CLI, the core benchmark, bag reading and summaries.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "elhs-sim = elhs_lab.cli:main",
            "elhs-bag = elhs_lab.bags.bag:main",
            "elhs-summary = elhs_lab.analysis.summary:main",
            "elhs-analyze = elhs_lab.analysis.cli:main",
            "elhs-identify = elhs_lab.identification.fit:main",
        ],
    },
)
