"""ament_python package comfort_eval (also installs with pip)."""

from glob import glob

from setuptools import find_packages, setup

package_name = "comfort_eval"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["config/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob(package_name + "/config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="cabrig maintainers",
    maintainer_email="maintainers@cabrig.invalid",
    description=open("package.xml").read().split("<description>")[1].split("</description>")[0],
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "bag_recorder_node = comfort_eval.recorder_node:main",
            "comfort_monitor_node = comfort_eval.monitor_node:main",
            "comfort_eval = comfort_eval.cli:main",
        ],
    },
)
