from setuptools import setup

package_name = "example_external_controller"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Active suspension rig maintainers",
    maintainer_email="rig@example.org",
    description="An example external controller for the active-suspension rig (a skyhook law).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "skyhook_controller = example_external_controller.skyhook_controller:main",
        ],
    },
)
