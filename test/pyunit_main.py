"""The one entry point of the package's Python unit tests (test/sim/*.py, test/ros/test_*.py).

Plain unittest when run by hand; JUnit XML through rosunit when catkin's run_tests passes
--gtest_output=xml:FILE (the flag catkin_run_tests_target gives every test, so one CMake rule
shape serves gtests and these). Each test module ends with
    sys.exit(pyunit_main.run(__name__, "<test name>", sys.argv))
after taking out any arguments of its own.
"""
import sys
import unittest

XML_FLAG = "--gtest_output=xml:"


def run(module_name, test_name, argv):
    """Runs every test of sys.modules[module_name]; 0 when all passed (plain unittest exits itself)."""
    xml = [a[len(XML_FLAG):] for a in argv if a.startswith(XML_FLAG)]
    if not xml:
        unittest.main(module=module_name, argv=list(argv))
        return 0
    import rosunit  # only under catkin: Debian's python3-rosunit
    suite = unittest.defaultTestLoader.loadTestsFromModule(sys.modules[module_name])
    result = rosunit.create_xml_runner("topo_em", test_name, results_file=xml[0]).run(suite)
    return 0 if result.wasSuccessful() else 1
