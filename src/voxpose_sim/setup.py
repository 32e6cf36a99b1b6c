from glob import glob

from setuptools import find_packages, setup

package_name = "voxpose_sim"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/data", sorted(glob("data/*"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="voxpose developers",
    maintainer_email="voxpose-dev@example.com",
    description="Synthetic multi-camera studio with ground truth: body, motion, Tsai cameras, rendering, recordings.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
        ],
    },
)
