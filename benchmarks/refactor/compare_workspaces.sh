#!/usr/bin/env bash
# Compares two workspaces of the same job file by file: every artifact must be byte-identical
# except its timing fields, which vary run to run and are masked before comparing:
#   manifest.yaml        created_utc, timings_s, digest and inputs (digests over the timings), and
#                        the output hashes of the files below (compared masked instead)
#   features.tsv         the seconds column (files before features_timing.tsv)   stats.csv  the *_us columns
#   features_timing.tsv  left out (seconds, and cache or computed)
#   ceres_report.txt     the "Time (in seconds)" blocks
#   stats.yaml           peak_rss_bytes, seconds_per_frame, frames_per_s, threads (of the run, not a result)
# and report/ folders are left out (the HTML report and metrics.json show the timings; `recon
# report` rewrites them from the artifacts compared here).
# Compare two fresh workspaces (rm -rf first): a rerun takes features from the cache, and says so.
# Prints each difference and a count; exit 0 when none.
#   benchmarks/refactor/compare_workspaces.sh WORKSPACE_A WORKSPACE_B
set -uo pipefail
exec /usr/bin/python3 - "$@" <<'PY'
import csv, io, os, sys
import yaml

TIMED = {"features.tsv", "stats.csv", "ceres_report.txt", "stats.yaml"}

def masked(path):
    name = os.path.basename(path)
    data = open(path, "rb").read()
    if name == "manifest.yaml":
        m = yaml.safe_load(data)
        for k in ("created_utc", "timings_s", "digest", "inputs"):
            m.pop(k, None)
        m["outputs"] = {k: v for k, v in (m.get("outputs") or {}).items() if os.path.basename(k) not in TIMED}
        return yaml.safe_dump(m, sort_keys=True).encode()
    text = data.decode("utf-8", "replace")
    if name == "features.tsv":
        rows = [l.split("\t") for l in text.splitlines()]
        col = rows[0].index("seconds") if rows and "seconds" in rows[0] else None
        return "\n".join("\t".join(c for i, c in enumerate(r) if i != col) for r in rows).encode()
    if name == "stats.csv":
        rows = list(csv.reader(io.StringIO(text)))
        keep = [i for i, h in enumerate(rows[0]) if not h.endswith("_us")] if rows else []
        return "\n".join(",".join(r[i] for i in keep if i < len(r)) for r in rows).encode()
    if name == "ceres_report.txt":
        out, skip = [], False
        for l in text.splitlines():
            if l.startswith("Time (in seconds):"):
                skip = True
            elif skip and l.startswith("Termination:"):
                skip = False
            if not skip:
                out.append(l)
        return "\n".join(out).encode()
    if name == "stats.yaml":
        out, skip = [], False
        for l in text.splitlines():
            if l.startswith(("peak_rss_bytes:", "frames_per_s:", "threads:")):
                continue
            if l.startswith("seconds_per_frame:"):
                skip = True
                continue
            if skip and l.startswith("  "):
                continue
            skip = False
            out.append(l)
        return "\n".join(out).encode()
    return data

def files(root):
    return {os.path.relpath(os.path.join(d, f), root) for d, _, fs in os.walk(root) for f in fs
            if "report" not in os.path.relpath(d, root).split(os.sep) and f != "features_timing.tsv"}

a, b = sys.argv[1], sys.argv[2]
fa, fb = files(a), files(b)
def workspace_of(root):
    for rel in sorted(files(root)):
        if rel.endswith("job.resolved.yaml"):
            return (yaml.safe_load(open(os.path.join(root, rel))) or {}).get("job", {}).get("workspace")
wa, wb = workspace_of(a), workspace_of(b)
if wa != wb:
    print(f"note: the workspaces were made at different paths ({wa} vs {wb}); config hashes cover absolute\n"
          "paths, so manifests and job.resolved.yaml differ for that alone: compare against a baseline made\n"
          "at the same path (benchmarks/refactor/baseline_at.sh; /work/baseline/at_<checkout> when it exists)")
diffs = 0
for rel in sorted(fa - fb):
    print("only in A:", rel); diffs += 1
for rel in sorted(fb - fa):
    print("only in B:", rel); diffs += 1
same = 0
for rel in sorted(fa & fb):
    if masked(os.path.join(a, rel)) != masked(os.path.join(b, rel)):
        hint = " (its source column says cache after a rerun: compare two fresh workspaces)" if rel.endswith("features.tsv") else ""
        print("differs:", rel + hint); diffs += 1
    else:
        same += 1
print(f"compare_workspaces: {same} files identical (timing fields masked), {diffs} differ")
sys.exit(1 if diffs else 0)
PY
