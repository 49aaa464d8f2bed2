from glob import glob

from setuptools import find_packages, setup

package_name = "elhs_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", glob("launch/*.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="elhs bench maintainers",
    maintainer_email="maintainers@elhs-bench.org",
    description="Recorder, run orchestrator, bag tools and launch file of the elhs node suite.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "recorder = elhs_bringup.recorder:main",
            "run = elhs_bringup.run:main",
            "play = elhs_bringup.play:main",
            "critical_path_sim = elhs_bringup.critical_path:main_sim",
            "critical_path_can = elhs_bringup.critical_path:main_can",
            "lifecycle = elhs_bringup.lifecycle:main",
            "commission = elhs_bringup.commission:main",
        ],
    },
)
