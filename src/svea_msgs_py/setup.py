from setuptools import find_packages, setup

package_name = "svea_msgs_py"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*", "tests", "tests.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    zip_safe=True,
    maintainer="svea maintainers",
    maintainer_email="maintainers@svea.invalid",
    description="svea message contract: topic names, QoS profiles and conversions to standard ROS 2 messages.",
    license="Apache-2.0",
    entry_points={"console_scripts": []},
)
