from glob import glob

from setuptools import find_packages, setup

package_name = "uwb_common"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        # The workspace's config/ is the one copy of every parameter and anchor file.
        (f"share/{package_name}/config", ["../../config/anchor_publisher.yaml"]),
        (f"share/{package_name}/config/anchors", glob("../../config/anchors/*.yaml")),
        (f"share/{package_name}/config/dds", ["../../config/dds/fastdds_loopback.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="UWB TDOA maintainers",
    maintainer_email="maintainers@uwb-tdoa.org",
    description="Shared anchor format, parameter helpers, anchor publisher and ROS test harness.",
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "anchor_publisher = uwb_common.executables:anchor_publisher",
        ],
    },
)
