import os
import xml.etree.ElementTree as ET

from setuptools import find_packages, setup

HERE = os.path.dirname(os.path.abspath(__file__))
# The version has one source, package.xml (ROS requires it there; the three svea packages
# carry the same one, checked by test/packaging/test_cli_help.py).
VERSION = ET.parse(os.path.join(HERE, "package.xml")).getroot().findtext("version").strip()

package_name = "svea_sim"

setup(
    name=package_name,
    version=VERSION,
    packages=find_packages(exclude=["test", "test.*", "tests", "tests.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    zip_safe=True,
    maintainer="svea maintainers",
    maintainer_email="maintainers@svea.invalid",
    description="svea simulator: the flexible-joint plant (3)-(5), the offline closed-loop simulator and the paper's scenarios.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "svea-sim = svea_sim.cli:main",
            "svea-bringup = svea_sim.bringup:main",
            "svea-analyze = svea_sim.analysis.cli:main",
            "hardware_sim = svea_sim.nodes.hardware_sim:main",
            "virtual_joint = svea_sim.virtual_device:main",
            "plant = svea_sim.nodes.plant:main",
        ],
        # the simulated plant as a joint of svea_control's control_node (joint: sim)
        "svea_control.joints": [
            "sim = svea_sim.nodes.plant:PlantNode",
        ],
        # the test rig's CAN between processes: python-can interface "unix_dgram"
        "can.interface": [
            "unix_dgram = svea_sim.unix_bus:UnixDatagramBus",
        ],
    },
)
