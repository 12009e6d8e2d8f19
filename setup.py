# Installs the simulator's Python package (src/topo_em_sim); see catkin_python_setup() in CMakeLists.txt.
from setuptools import setup
from catkin_pkg.python_setup import generate_distutils_setup

setup(**generate_distutils_setup(packages=["topo_em_sim"], package_dir={"": "src"}))
