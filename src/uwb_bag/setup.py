from setuptools import find_packages, setup

package_name = "uwb_bag"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="UWB TDOA maintainers",
    maintainer_email="maintainers@uwb-tdoa.org",
    description="Bags of the UWB TDOA stack: reading flights (ROS 1 and ROS 2), playing and recording them.",
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "play = uwb_bag.executables:play",
            "record = uwb_bag.executables:record",
        ],
    },
)
