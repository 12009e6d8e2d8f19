"""package.xml against what the package uses, so that `rosdep install --from-paths src` gives a
Noetic user everything the installed code imports or the build finds:
- every module the installed Python (src/topo_em_sim, src/tools/{simulate,plot_states.py,static_tf})
  imports, at any depth (imports inside functions included), is the standard library, the package
  itself, or comes with a key of package.xml's <depend> / <exec_depend>;
- every catkin component CMakeLists.txt finds has a <depend> / <build_depend>, and every other
  package it finds (find_package, pkg_check_modules) a key (<test_depend> for the test-only ones).

And the launch files' arguments: every <arg> a launch file declares (not one it passes to an
include) has a doc, which `roslaunch --ros-args FILE` prints.

Run: /usr/bin/python3 test/ros/test_package_manifest.py
"""

import ast
import importlib.util
import os
import re
import sys
import sysconfig
import unittest
import xml.etree.ElementTree as ET

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(REPO, "test"))
import pyunit_main  # noqa: E402  (test/pyunit_main.py)

INSTALLED_PYTHON = ([os.path.join("src", "topo_em_sim", f)
                     for f in sorted(os.listdir(os.path.join(REPO, "src", "topo_em_sim"))) if f.endswith(".py")]
                    + [os.path.join("src", "tools", f) for f in ("simulate", "plot_states.py", "static_tf")])
OWN = {"topo_em", "topo_em_sim"}
# Module -> the rosdep key that provides it, where the two names differ. A ROS package's Python
# module has its package's name (rospy, rosbag, sensor_msgs, ...), which is its key.
PYTHON_KEYS = {"numpy": "python3-numpy", "scipy": "python3-scipy", "PIL": "python3-pil",
               "yaml": "python3-yaml", "matplotlib": "python3-matplotlib",
               "genpy": "message_runtime"}  # genpy comes with message_runtime
# CMake find_package() name -> key.
CMAKE_KEYS = {"Eigen3": "eigen", "ZLIB": "zlib", "Qt5": "qtbase5-dev", "PkgConfig": "pkg-config",
              "catkin": "catkin", "roslaunch": "roslaunch", "rostest": "rostest"}


def is_stdlib(module, names=getattr(sys, "stdlib_module_names", None)):
    """True for a module of Python's standard library. sys.stdlib_module_names is Python 3.10+
    (Debian 12); Noetic's Python 3.8 finds the module and asks whether it lives in the stdlib
    directory (not in a site- or dist-packages directory)."""
    if names is not None:
        return module in names
    if module in sys.builtin_module_names:
        return True
    spec = importlib.util.find_spec(module)
    origin = getattr(spec, "origin", None) or ""
    if origin in ("built-in", "frozen"):  # e.g. os is frozen from Python 3.11
        return True
    return (origin.startswith(sysconfig.get_paths()["stdlib"])
            and "site-packages" not in origin and "dist-packages" not in origin)


def manifest_keys(*tags):
    root = ET.parse(os.path.join(REPO, "package.xml")).getroot()
    return {e.text.strip() for tag in tags for e in root.findall(tag)}


def imported_modules(path):
    """Top-level names of every import in the file (absolute imports only; relative ones are
    the package's own)."""
    with open(os.path.join(REPO, path)) as f:
        tree = ast.parse(f.read(), filename=path)
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


class ImportedModulesTest(unittest.TestCase):
    def test_the_scanner_sees_nested_and_from_imports(self):
        # static_tf imports rospy and the message modules inside main(), not at the top.
        self.assertTrue({"rospy", "geometry_msgs", "tf2_msgs", "math", "sys"} <= imported_modules(
            os.path.join("src", "tools", "static_tf")))
        # occupancy.py imports PIL inside read_image() only.
        self.assertIn("PIL", imported_modules(os.path.join("src", "topo_em_sim", "occupancy.py")))

    def test_stdlib_without_the_310_list(self):
        # The Python 3.8 path (Noetic), on this Python: the same answers as the list.
        for module in ("os", "math", "sys", "dataclasses", "xml", "unittest"):
            self.assertTrue(is_stdlib(module, names=None), module)
        for module in ("numpy", "yaml", "rospy", "topo_em_sim"):
            self.assertFalse(is_stdlib(module, names=None), module)

    def test_every_installed_import_is_declared(self):
        declared = manifest_keys("depend", "exec_depend")
        missing = []
        for path in INSTALLED_PYTHON:
            for module in sorted(imported_modules(path)):
                if is_stdlib(module) or module in OWN:
                    continue
                key = PYTHON_KEYS.get(module, module)
                if key not in declared:
                    missing.append("%s imports %s: no <depend> or <exec_depend> on %s" % (path, module, key))
        self.assertEqual(missing, [])


class CMakeDependenciesTest(unittest.TestCase):
    def cmake(self):
        with open(os.path.join(REPO, "CMakeLists.txt")) as f:
            return f.read()

    def test_catkin_components_are_declared(self):
        text = self.cmake()
        m = re.search(r"set\(TOPO_EM_CATKIN_COMPONENTS(.*?)\)", text, re.S)
        self.assertIsNotNone(m, "CMakeLists.txt no longer sets TOPO_EM_CATKIN_COMPONENTS")
        components = m.group(1).split()
        self.assertIn("roscpp", components)
        declared = manifest_keys("depend", "build_depend")
        self.assertEqual([c for c in components if c not in declared], [])

    def test_system_libraries_are_declared(self):
        text = self.cmake()
        # rostest and roslaunch are found under CATKIN_ENABLE_TESTING only: test keys count.
        declared = manifest_keys("depend", "build_depend", "buildtool_depend", "test_depend")
        found = set(re.findall(r"find_package\((\w+)", text))
        self.assertTrue({"catkin", "Eigen3", "ZLIB", "Qt5"} <= found)
        unknown = sorted(found - set(CMAKE_KEYS))
        self.assertEqual(unknown, [], "add the rosdep key of these find_package() names to CMAKE_KEYS")
        self.assertEqual(sorted(n for n in found if CMAKE_KEYS[n] not in declared), [])
        # pkg-config module names here are their rosdep keys (yaml-cpp).
        modules = set(re.findall(r"pkg_check_modules\(\w+ REQUIRED ([\w-]+)", text))
        self.assertEqual(sorted(modules - declared), [])


class LaunchArgumentsTest(unittest.TestCase):
    def launch_files(self):
        files = []
        for root, _, names in os.walk(os.path.join(REPO, "launch")):
            files += [os.path.join(root, n) for n in names if n.endswith(".launch")]
        return sorted(files)

    def test_every_declared_argument_has_a_doc(self):
        files = self.launch_files()
        self.assertGreaterEqual(len(files), 7)  # pipeline, demo, five robot presets
        undocumented = []
        for path in files:
            root = ET.parse(path).getroot()  # also: the file is well-formed XML
            for arg in root.iter("arg"):
                if "value" in arg.attrib:
                    continue  # passed to an <include>, documented where it is declared
                if not arg.get("doc", "").strip():
                    undocumented.append("%s: %s" % (os.path.relpath(path, REPO), arg.get("name")))
        self.assertEqual(undocumented, [])

    def test_included_arguments_come_from_the_command_line(self):
        # A value fixed in an <include> cannot be changed from roslaunch's command line, and
        # roslaunch ignores an argument no file declares: a robot preset's features_config:=FILE
        # was accepted and did nothing. Each value passed is the includer's own argument.
        fixed_on_purpose = {("demo.launch", "use_sim_time")}  # the demo plays its bag with --clock
        fixed = []
        for path in self.launch_files():
            root = ET.parse(path).getroot()
            for include in root.iter("include"):
                for arg in include.findall("arg"):
                    name = arg.get("name")
                    if arg.get("value") != "$(arg %s)" % name and (os.path.basename(path), name) not in fixed_on_purpose:
                        fixed.append("%s: %s = %s" % (os.path.relpath(path, REPO), name, arg.get("value")))
        self.assertEqual(fixed, [])


if __name__ == "__main__":
    sys.exit(pyunit_main.run(__name__, "test_package_manifest", sys.argv))
