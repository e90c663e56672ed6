"""Splits a `perf record -s` profile of the update bench by thread and groups each side by owner.

Usage: python3 thread_profile.py PERF.DATA -> each thread's share of the samples and how busy it
was over the sampled window (samples / (frequency x duration)), then markdown rows: the update's
threads (rayon's workers) and the main thread (the bench's set-up: agent construction, replay
filling), as shares of all samples, with the owners of ../speed-im2col-phases/group_profile.py.
"""
import os
import re
import subprocess
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "speed-im2col-phases"))
from group_profile import grouped  # noqa: E402


def report(data, *args):
    out = subprocess.run(
        ["perf", "report", "-i", data, "--no-children", "--stdio", "-g", "none", *args],
        capture_output=True, text=True, check=True).stdout
    return [line for line in out.splitlines() if re.match(r"\s+[\d.]+%", line)]


data = sys.argv[1]
rows = []  # (tid, share of all samples, symbol)
for line in report(data, "--sort", "pid,symbol"):
    share, tid, symbol = re.match(r"\s*([\d.]+)%\s+(\d+):\S+\s+(.*)", line).groups()
    rows.append((int(tid), float(share), symbol))
threads = {}
for tid, share, _ in rows:
    threads[tid] = threads.get(tid, 0.0) + share
main = min(threads)
header = subprocess.run(["perf", "report", "-i", data, "--header-only"],
                        capture_output=True, text=True, check=True).stdout
duration_s = float(re.search(r"sample duration :\s*([\d.]+) ms", header).group(1)) / 1000
frequency = int(re.search(r"sample_freq \} = (\d+)", header).group(1))
counts = {}
for line in report(data, "-n", "--sort", "pid"):
    count, tid = re.match(r"\s*[\d.]+%\s+(?:[\d.]+%\s+)?(\d+)\s+(\d+):", line).groups()
    counts[int(tid)] = int(count)
print("threads over %.1f s of samples at %d Hz: share of all samples, busy fraction of the window:"
      % (duration_s, frequency))
for tid, share in sorted(threads.items(), key=lambda t: -t[1]):
    print("  %d%s %.2f %%, busy %.2f" % (tid, " (main)" if tid == main else "", share,
                                       counts[tid] / (frequency * duration_s)))
sides = [grouped((share, symbol) for tid, share, symbol in rows if tid != main),
         grouped((share, symbol) for tid, share, symbol in rows if tid == main)]
print("| where | update threads | main thread (set-up) |")
print("|---|---|---|")
for group in sides[0]:
    print("| %s | %.1f %% | %.1f %% |" % (group, sides[0][group], sides[1][group]))
print("| total | %.1f %% | %.1f %% |" % (sum(sides[0].values()), sum(sides[1].values())))
