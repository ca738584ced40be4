from glob import glob

from setuptools import find_packages, setup

package_name = "fxts_analysis"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="fxts maintainers",
    maintainer_email="fxts@example.com",
    description="The analysis of fxts (no ROS): scenarios, summaries, the safety verdict, plots and reports, the single-process loop, sweeps and studies.",
    license="Apache-2.0",
)
