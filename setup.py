from glob import glob

from setuptools import find_packages, setup

package_name = "gyropto_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml") + glob("config/*.npz") + glob("config/*.csv")
                                             + glob("config/*.xml")),
        ("share/" + package_name + "/launch", glob("launch/*.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="GyroPTO developers",
    maintainer_email="gyropto-dev@gyropto-wave.org",
    description="Digital twin and semi-active controller of the GyroPTO wave-energy point absorber.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim_node = gyropto_ros.sim_node:main",
            "controller_node = gyropto_ros.controller_node:main",
            "wave_node = gyropto_ros.wave_node:main",
            "bag_record = gyropto_ros.bag_record:main",
            "bag_play = gyropto_ros.bag_play:main",
            "gyropto = gyropto_ros.cli:main",
        ],
    },
)
