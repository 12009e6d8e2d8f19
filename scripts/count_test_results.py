#!/usr/bin/env python3
"""Counts test cases in catkin's result XML and prints 'N passed, N failed, N skipped'.

Exit status: 0 when at least one test ran and none failed or errored, 1 otherwise.
Each test target writes one XML file; rostest writes a rostest-*.xml summary beside the
rosunit-<test-name>.xml of its test node. The summary has one case per <test>, "test<test-name>",
which passes whenever the node ran and wrote results, whatever they say: the node's own cases
are counted from its rosunit file, and the summary's case only where that file is missing (a
node that crashed or timed out) or where it failed with none of the node's cases failing.
"""
import os
import re
import sys
import xml.etree.ElementTree as ET


def suites(root):
    if root.tag == "testsuite":
        return [root]
    return list(root.iter("testsuite"))


def count_file(path):
    """(passed, failed, skipped, failed_names) for one result file."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        return 0, 1, 0, ["%s: unreadable result XML (%s)" % (os.path.basename(path), e)]
    passed = failed = skipped = 0
    names = []
    cases = list(root.iter("testcase"))
    for case in cases:
        name = "%s.%s" % (case.get("classname", "?"), case.get("name", "?"))
        if case.find("failure") is not None or case.find("error") is not None:
            failed += 1
            names.append(name)
        elif case.find("skipped") is not None or case.get("status") == "notrun" or case.get("result") == "skipped":
            skipped += 1
        else:
            passed += 1
    if not cases:
        # A target that crashed before writing cases still reports failures/errors on the suite.
        for s in suites(root):
            bad = int(s.get("failures", 0)) + int(s.get("errors", 0))
            if bad:
                failed += bad
                names.append("%s (%s)" % (s.get("name", os.path.basename(path)), os.path.basename(path)))
    return passed, failed, skipped, names


def count_rostest(path, rosunit, used):
    """count_file() for a rostest summary, each <test> counted from its node's rosunit file."""
    try:
        cases = list(ET.parse(path).getroot().iter("testcase"))
    except ET.ParseError:
        cases = []
    if not cases:
        return count_file(path)
    passed = failed = skipped = 0
    names = []
    for case in cases:
        name = case.get("name", "?")
        test_name = name[len("test"):] if name.startswith("test") else name
        summary_failed = case.find("failure") is not None or case.find("error") is not None
        if test_name in rosunit:
            used.add(test_name)
            p, fl, s, n = count_file(rosunit[test_name])
            if summary_failed and not fl:
                fl, n = 1, ["%s (%s)" % (name, os.path.basename(path))]
        elif summary_failed:
            p, fl, s, n = 0, 1, 0, ["%s (%s)" % (name, os.path.basename(path))]
        else:
            p, fl, s, n = 1, 0, 0, []
        passed += p
        failed += fl
        skipped += s
        names += n
    return passed, failed, skipped, names


def main():
    results, log = sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else None
    files = []
    for dirpath, _, filenames in os.walk(results):
        for f in filenames:
            if f.endswith(".xml"):
                files.append(os.path.join(dirpath, f))
    rosunit = {os.path.basename(f)[len("rosunit-"):-len(".xml")]: f
               for f in files if os.path.basename(f).startswith("rosunit-")}
    used = set()
    total_p = total_f = total_s = 0
    failed_names = []
    for f in sorted(files):
        base = os.path.basename(f)
        if base.startswith("rosunit-"):
            continue  # counted through its rostest summary, or below when it has none
        if base.startswith("rostest-"):
            p, fl, s, names = count_rostest(f, rosunit, used)
        else:
            p, fl, s, names = count_file(f)
        total_p += p
        total_f += fl
        total_s += s
        failed_names += names
    for name in sorted(set(rosunit) - used):
        p, fl, s, names = count_file(rosunit[name])
        total_p += p
        total_f += fl
        total_s += s
        failed_names += names
    # A test target that errored before writing its XML (e.g. a bad command line) shows only in the log.
    if log and os.path.exists(log):
        written = " ".join(os.path.basename(f) for f in files)
        for target in sorted(set(re.findall(r"\*\*\* \[[^\]]*_run_tests_topo_em_([A-Za-z0-9]+)_(\S+?)\]", open(log, errors="replace").read()))):
            kind, name = target
            if name not in written:
                total_f += 1
                failed_names.append("%s %s: the test target failed without writing results" % (kind, name))
    for n in failed_names:
        print("FAILED: " + n)
    if (total_f or total_p == 0) and log and os.path.exists(log):
        print("---- see %s ----" % log)
    line = "%d passed, %d failed" % (total_p, total_f)
    if total_s:
        line += ", %d skipped" % total_s
    print(line)
    if total_p == 0 and total_f == 0:
        print("no test ran", file=sys.stderr)
        return 1
    return 1 if total_f else 0


if __name__ == "__main__":
    sys.exit(main())
