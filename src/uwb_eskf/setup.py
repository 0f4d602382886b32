from setuptools import find_packages, setup

package_name = "uwb_eskf"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        # The workspace's config/ is the one copy of every parameter file.
        (f"share/{package_name}/config", ["../../config/eskf.yaml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="UWB TDOA maintainers",
    maintainer_email="maintainers@uwb-tdoa.org",
    description="Error-state Kalman filter fusing UWB TDOA and IMU: the live node and offline replay.",
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "replay = uwb_eskf.executables:replay",
            "eskf_node = uwb_eskf.executables:eskf_node",
        ],
    },
)
