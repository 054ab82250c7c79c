"""Map the repository's top-level folders to the ``immunav`` namespace: framework/ is ``immunav.framework``, etc.

Generated rather than listed by hand so that no subpackage can be left out of the wheel (a hand-kept list
fails silently). Everything else is in pyproject.toml.
"""

from setuptools import find_namespace_packages, setup

TOPS = ("framework", "scenarios", "agents")

packages, package_dir = [], {}
for top in TOPS:
    for sub in [top] + [f"{top}.{p}" for p in find_namespace_packages(where=top, exclude=["*__pycache__*"])]:
        name = f"immunav.{sub}"
        packages.append(name)
        package_dir[name] = sub.replace(".", "/")

setup(
    packages=packages,
    package_dir=package_dir,
    package_data={name: ["*.json", "*.toml", "*.yaml", "*.graphml", "*.npz", "py.typed"] for name in packages},
)
