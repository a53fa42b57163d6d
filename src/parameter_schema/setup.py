"""ament_python package parameter_schema.

Built by colcon on a ROS 2 install; installed editable into .venv by scripts/setup.sh.
"""

from setuptools import find_packages, setup

package_name = "parameter_schema"

setup(
    name=package_name,
    version="0.1.0",
    # Listed explicitly (not only found) so an editable install maps the package even before its
    # __init__.py exists; subpackages are found.
    packages=sorted({package_name, *find_packages(include=[f"{package_name}.*"])}),
    package_data={package_name: ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Active suspension rig maintainers",
    maintainer_email="rig@example.org",
    description="The one parameter schema of the rig: node parameters, road profiles, gains (pure Python).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
        ],
    },
)
