"""Plot particle-steps/s against N from `warpdem bench` output lines (and roofline probe lines).

    python examples/benchmarks/plot_throughput.py BENCH_LOG [BENCH_LOG ...] --out docs/img/throughput_vs_n.png

Each `warpdem bench` row becomes a point; rows of one shape, law and precision are joined by a
line. `dembench` RESULT lines (../shared/tools/roofline/) are drawn as reference marks.
"""

from __future__ import annotations

import argparse
import re
from collections import defaultdict

ROW = re.compile(r"^(?P<device>.+?\))\s+N=(?P<n>\d+)\s+(?P<shape>\S+(?: 1:\S+)?)\s+(?P<law>\S+)\s+(?P<precision>float\d+)\s+"
                 r"(?P<rate>[\d.e+]+) particle-steps/s")
PROBE = re.compile(r"lattice=(?P<lattice>\w+) N=(?P<n>\d+).*all: [\d.]+ ns/pstep = (?P<rate>[\d.e+]+) pstep/s")


def read(paths):
    series, probes, device = defaultdict(list), [], ""
    for path in paths:
        for line in open(path):
            m = ROW.match(line.strip())
            if m:
                device = m["device"]
                series[f"{m['shape']}, {m['precision']}"].append((int(m["n"]), float(m["rate"])))
            p = PROBE.search(line)
            if p:
                probes.append((p["lattice"], int(p["n"]), float(p["rate"])))
    return series, probes, device


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("logs", nargs="+")
    parser.add_argument("--out", default="throughput_vs_n.png")
    args = parser.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series, probes, device = read(args.logs)
    fig, ax = plt.subplots(figsize=(6, 4))
    markers = "osD^v<>"
    for k, (label, points) in enumerate(sorted(series.items())):
        points.sort()
        ax.plot([n for n, _ in points], [r for _, r in points], markers[k % len(markers)] + ("-" if len(points) > 1 else ""),
                ms=9 - 2 * (k % 3), mfc="none" if k % 2 else None, label=label)
    for lattice, n, rate in probes:
        ax.plot([n], [rate], "k*", ms=10)
        ax.annotate(f"minimal fused CUDA step ({lattice})", (n, rate), textcoords="offset points", xytext=(-150, 5),
                    fontsize=8)
    ax.axhline(3e9, color="gray", ls="--", lw=0.8)
    ax.annotate("target 3e9", (1e4, 3e9), textcoords="offset points", xytext=(0, 3), fontsize=8, color="gray")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("particles N")
    ax.set_ylabel("particle-steps / s")
    ax.set_title(f"warpdem bench on {device}", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=130)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
