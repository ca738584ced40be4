
from setuptools import find_packages, setup

package_name = "fxts_bag"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="fxts maintainers",
    maintainer_email="fxts@example.com",
    description="The bag tools of fxts: the MCAP recorder, repair, replay, topic inspection and the live view.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "fxts_recorder = fxts_bag.recorder_node:main",
        ],
    },
)
