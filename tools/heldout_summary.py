"""Print the normalised reward and the endings of `fisher evaluate --out` files.

Usage: python tools/heldout_summary.py FILE...
"""
import json
import sys
from collections import Counter

for path in sys.argv[1:]:
    doc = json.load(open(path))
    ends = Counter(e["reason"] for e in doc["episodes"])
    full = ends.pop("time_limit", 0)
    rest = ", ".join(f"{k} {v}" for k, v in sorted(ends.items()))
    line = f"{path}: {doc['normalised_reward']:.2f}, {full} of {len(doc['episodes'])} full"
    print(line + (f"; {rest}" if rest else ""))
