#!/usr/bin/python3
"""Runs the reliability suite (every tests/reliability/test_*.py) against a real penumbrad and
prints the figures the tests recorded: faults injected and survived, bad inputs tried, load
held, memory. Exit status 0 only if every test passed.

    tests/reliability/suite.py [BUILD_DIR] [-k PATTERN]   # BUILD_DIR default: build
    env: RELIABILITY_FIGURES=FILE also writes the figures as JSON; KEEP=1 keeps work folders
"""
import json
import os
import sys
import time
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.dont_write_bytecode = True  # no __pycache__ in the source tree

import harness  # noqa: E402


def main(argv):
    args = list(argv)
    pattern = None
    if "-k" in args:
        i = args.index("-k")
        pattern = args[i + 1]
        del args[i:i + 2]
    if args:
        os.environ["PENUMBRA_BUILD_DIR"] = os.path.abspath(args[0])
    binary = harness.daemon_binary()
    if not os.access(binary, os.X_OK):
        print("reliability: %s is not built" % binary)
        return 1
    loader = unittest.TestLoader()
    if pattern:
        loader.testNamePatterns = ["*%s*" % pattern]
    tests = loader.discover(HERE, pattern="test_*.py", top_level_dir=HERE)
    t0 = time.monotonic()
    result = unittest.TextTestRunner(verbosity=2, stream=sys.stdout).run(tests)
    seconds = time.monotonic() - t0
    figures = harness.figures()
    print("\n==== reliability figures (%d tests, %.0f s)" % (result.testsRun, seconds))
    for name in sorted(figures):
        print("  %-48s %s" % (name, json.dumps(figures[name])))
    if os.environ.get("RELIABILITY_FIGURES"):
        with open(os.environ["RELIABILITY_FIGURES"], "w") as f:
            json.dump({"tests": result.testsRun, "seconds": round(seconds, 1),
                       "passed": result.wasSuccessful(), "figures": figures}, f, indent=1)
    return 0 if result.wasSuccessful() else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
