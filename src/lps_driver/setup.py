from setuptools import find_packages, setup

package_name = "lps_driver"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        # The workspace's config/ is the one copy of every parameter file.
        (f"share/{package_name}/config", ["../../config/lps_driver.yaml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="UWB TDOA maintainers",
    maintainer_email="maintainers@uwb-tdoa.org",
    description="Bitcraze Loco Positioning node (sniffer) and LSM9DS1 driver: TDOA and IMU topics.",
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "lps_driver_node = lps_driver.executables:lps_driver_node",
            "lps_emulator = lps_driver.executables:lps_emulator",
        ],
    },
)
