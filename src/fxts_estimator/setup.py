from setuptools import find_packages, setup

package_name = "fxts_estimator"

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
    description="The state estimator of fxts: an extended Kalman filter on the nonlinear Segway model.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "fxts_estimator = fxts_estimator.node:main",
        ],
    },
)
