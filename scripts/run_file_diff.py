#!/usr/bin/python3
"""Two run files compared bit for bit: every group, attribute and dataset.

    scripts/run_file_diff.py A.h5 B.h5 [--ignore-attr NAME ...]

Prints the paths that differ on one line, sorted and space-separated (`/group/dataset`,
`/group@attribute`; empty when there are none), and exits 0 when the files are the same,
1 when they differ, 2 when one cannot be read. A dataset differs when its type, shape or
bytes do; an attribute when its bytes do; a path present in one file only is a
difference. Used by tests/test_distributed.cpp and bench/mpi_scaling.sh (with
--ignore-attr command_line, since their command lines differ).
"""
import argparse
import sys

import h5py
import numpy as np


def differences(a, b, ignore):
    out = []

    def walk(x, y, path):
        for k in set(x.attrs) | set(y.attrs):
            if k in ignore:
                continue
            if k not in x.attrs or k not in y.attrs or \
                    np.asarray(x.attrs[k]).tobytes() != np.asarray(y.attrs[k]).tobytes():
                out.append(path + "@" + k)
        xd, yd = isinstance(x, h5py.Dataset), isinstance(y, h5py.Dataset)
        if xd or yd:
            if not (xd and yd) or x.dtype != y.dtype or x.shape != y.shape or x[()].tobytes() != y[()].tobytes():
                out.append(path)
            return
        for k in set(x) | set(y):
            if k not in x or k not in y:
                out.append(path + "/" + k)
            else:
                walk(x[k], y[k], path + "/" + k)

    walk(a, b, "")
    return sorted(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--ignore-attr", action="append", default=[], help="an attribute name not compared")
    args = ap.parse_args()
    try:
        with h5py.File(args.a, "r") as a, h5py.File(args.b, "r") as b:
            d = differences(a, b, set(args.ignore_attr))
    except OSError as e:
        print("run_file_diff: %s" % e, file=sys.stderr)
        return 2
    print(" ".join(d))
    return 1 if d else 0


if __name__ == "__main__":
    sys.exit(main())
