from setuptools import find_packages, setup

package_name = "fxts_kernels"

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
    description="The numerical step of fxts (no ROS): the Segway's equations, RK4, the barrier QP and the moving "
                "reference in one plain module, compiled by numba as it is where numba is installed.",
    license="Apache-2.0",
)
