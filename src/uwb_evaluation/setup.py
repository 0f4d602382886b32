from setuptools import find_packages, setup

package_name = "uwb_evaluation"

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
    description="System evaluation: runs judged against truth and the placement bound, the report, uwb-evaluate.",
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "uwb-evaluate = uwb_evaluation.executables:uwb_evaluate",
            "handheld_emulator = uwb_evaluation.executables:handheld_emulator",
        ],
    },
)
