from glob import glob

from setuptools import find_packages, setup

package_name = "uwb_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        # Where `ros2 launch uwb_bringup <file>` looks.
        (f"share/{package_name}/launch", glob("launch/*.launch.py")),
        # The handheld as a systemd service (README: "The Pi as an appliance").
        (f"share/{package_name}/systemd", ["systemd/uwb-handheld.service"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="UWB TDOA maintainers",
    maintainer_email="maintainers@uwb-tdoa.org",
    description="Launch files and the deployment's wiring: the handheld, several agents, the placement service.",
    license="BSD-3-Clause",
)
