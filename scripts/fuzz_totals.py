"""Sums, per target, every coverage-guided fuzzing run recorded under a results folder: the
table.md row that scripts/fuzz_plateau.sh writes for each run.

    python3 scripts/fuzz_totals.py [DIR]   (default docs/results; reads DIR/fuzz-*/<target>/table.md,
                                            where <target> may end in -seed<N>)
"""

import glob
import os
import re
import sys


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else "docs/results"
    totals = {}
    for path in sorted(glob.glob(os.path.join(root, "fuzz-*", "*", "table.md"))):
        target = re.sub(r"-seed\d+$", "", os.path.basename(os.path.dirname(path)))
        lines = open(path).read().splitlines()
        if len(lines) < 3:
            sys.exit(f"{path}: expected a header, a rule and a row, found {len(lines)} lines")
        header = [c.strip() for c in lines[0].strip("|").split("|")]
        row = dict(zip(header, (c.strip() for c in lines[-1].strip("|").split("|"))))
        if row.get("target") != target:
            sys.exit(f"{path}: the last line is not a row for {target}")
        t = totals.setdefault(target, [0, 0.0, 0, 0, 0])
        t[0] += 1
        t[1] += float(row["seconds"])
        t[2] += int(row["runs"])
        t[3] += row["ended by"] == "plateau"
        t[4] += int(row["findings"])
    if not totals:
        sys.exit(f"{root}: no fuzz-*/<target>/table.md")
    print("| target | runs recorded | hours | inputs run | ended at a plateau | findings |")
    print("|---|---|---|---|---|---|")
    for target, (n, seconds, runs, plateaus, findings) in sorted(totals.items()):
        print(f"| {target} | {n} | {seconds / 3600:.1f} | {runs / 1e6:.2f} million | {plateaus} "
              f"| {findings} |")


if __name__ == "__main__":
    main()
