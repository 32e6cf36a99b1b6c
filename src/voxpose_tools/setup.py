from setuptools import find_packages, setup

package_name = "voxpose_tools"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", ["launch/voxpose.launch.py"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="voxpose developers",
    maintainer_email="voxpose-dev@example.com",
    description="Tools around the voxpose graph: the voxpose command, supervisor, process, live and demo, "
                "bag player and recorder, launch file.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "bag_player = voxpose_tools.bag_player:main",
            "bag_recorder = voxpose_tools.bag_recorder:main",
            "supervisor = voxpose_tools.supervisor:main",
        ],
    },
)
