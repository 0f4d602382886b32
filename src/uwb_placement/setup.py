from glob import glob

from setuptools import find_packages, setup

package_name = "uwb_placement"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        # The workspace's config/ is the one copy of every parameter and environment file.
        (f"share/{package_name}/config", ["../../config/placement.yaml"]),
        (f"share/{package_name}/config/environments", glob("../../config/environments/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="UWB TDOA maintainers",
    maintainer_email="maintainers@uwb-tdoa.org",
    description="UWB anchor placement: TDOA bound with NLOS bias, optimizer, heatmaps, service and CLI.",
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "placement = uwb_placement.executables:placement",
            "placement_node = uwb_placement.executables:placement_node",
            "placement_client = uwb_placement.executables:placement_client",
        ],
    },
)
