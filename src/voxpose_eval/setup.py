from setuptools import find_packages, setup

package_name = "voxpose_eval"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["report_assets/*.js", "report_assets/*.css"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="voxpose developers",
    maintainer_email="voxpose-dev@example.com",
    description="Evaluation against ground truth (contract section 5 metrics, voxpose eval) and figures.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
        ],
    },
)
