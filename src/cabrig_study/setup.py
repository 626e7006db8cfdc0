"""ament_python package cabrig_study (also installs with pip)."""

from setuptools import find_packages, setup

package_name = "cabrig_study"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="cabrig maintainers",
    maintainer_email="maintainers@cabrig.invalid",
    description=open("package.xml").read().split("<description>")[1].split("</description>")[0],
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "cabrig_study = cabrig_study.cli:main",
            "cabrig_sweep = cabrig_study.sweep:main",
            "cabrig_tune = cabrig_study.tune:main",
            "plant_with_recorder = cabrig_study.compose:main",
            "plant_with_mux = cabrig_study.compose:mux_main",
        ],
    },
)
