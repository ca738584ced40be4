from setuptools import find_packages, setup

package_name = "segway_sim"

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
    description="The nonlinear 4-state Segway plant of fxts, integrated at a fixed step and published as a ROS 2 node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "segway_sim = segway_sim.node:main",
            "segway_sensor = segway_sim.sensor_node:main",
            "segway_frames = segway_sim.frames_node:main",
        ],
    },
)
