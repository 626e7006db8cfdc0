"""ament_python package cab_controller (also installs with pip)."""

from glob import glob

from setuptools import find_packages, setup

package_name = "cab_controller"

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
            "passive_controller = cab_controller.nodes:passive_main",
            "skyhook_controller = cab_controller.nodes:skyhook_main",
            "modal_skyhook_controller = cab_controller.nodes:modal_skyhook_main",
            "lqr_controller = cab_controller.nodes:lqr_main",
            "lqg_controller = cab_controller.nodes:lqg_main",
            "sh_add_controller = cab_controller.nodes:sh_add_main",
            "hybrid_controller = cab_controller.nodes:hybrid_main",
            "damper_mux = cab_controller.mux_node:main",
            "controller_select = cab_controller.select_node:main",
        ],
    },
)
