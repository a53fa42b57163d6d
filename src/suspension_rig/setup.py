"""ament_python package suspension_rig.

Built by colcon on a ROS 2 install; installed editable into .venv by scripts/setup.sh.
"""

from glob import glob

from setuptools import find_packages, setup

package_name = "suspension_rig"

setup(
    name=package_name,
    version="0.1.0",
    # Listed explicitly (not only found) so an editable install maps the package even before its
    # __init__.py exists; subpackages are found.
    packages=sorted({package_name, *find_packages(include=[f"{package_name}.*"])}),
    package_data={package_name: ["py.typed", "*.yaml", "*.json"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        # Globbed so launch files, configs and scenarios added later are installed without editing this file.
        (f"share/{package_name}/launch", glob("launch/*.launch.py")),
        (f"share/{package_name}/config", glob("config/*.yaml")),
        # scenarios/ is a symlink to ros2_ws/scenarios: data files must lie inside the package for
        # colcon --symlink-install (a ../ path would be linked outside its build directory).
        (f"share/{package_name}/scenarios", sorted(glob("scenarios/*.yaml"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Active suspension rig maintainers",
    maintainer_email="rig@example.org",
    description="Bring-up and tools of the active-suspension rig: simulator, studies, bags, launcher, CLI.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            # aliases of suspension_bags' executables, kept for a release after they moved there
            "recorder_node = suspension_bags.recorder_node:main",
            "player_node = suspension_bags.player_node:main",
            "view_node = suspension_view.view_node:main",
            "rig = suspension_rig.cli:main",
        ],
    },
)
