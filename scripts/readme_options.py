#!/usr/bin/env python3
"""Rewrites the ```yaml block under "## Parameters" in each component README
with what the component's own --print-config prints (every option, its
default and its documentation), so the READMEs cannot drift from the code.

usage: python3 scripts/readme_options.py [--check] [build/bin]   (after a build)
  --check: change nothing; exit 1 naming each README that differs (a test)
"""
import os
import re
import subprocess
import sys

args = [a for a in sys.argv[1:] if a != "--check"]
CHECK = "--check" in sys.argv[1:]
BIN = os.path.abspath(args[0]) if args else "build/bin"
EXES = {
    "global_mapper": "helimap-global-mapper",
    "local_mapper": "helimap-local-mapper",
    "map_merger": "helimap-map-merger",
    "map_replica": "helimap-map-replica",
    "nav_source": "helimap-nav-source",
    "scanner_driver": "helimap-scanner-driver",
    "ground_station": "helimap-ground",
    "planner": "helimap-planner",
    "position_fix": "helimap-position-fix",
}
root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
changed = 0
for comp, exe in EXES.items():
    readme = os.path.join(root, "components", comp, "README.md")
    text = open(readme).read()
    m = re.search(r"(## Parameters\n(?:(?!\n## ).)*?```yaml\n)(.*?)(\n```)", text, re.S)
    if not m:
        continue  # no generated block in this README
    out = subprocess.run([os.path.join(BIN, exe), "--print-config"], capture_output=True, text=True, check=True,
                         cwd=root).stdout.rstrip("\n")
    if out != m.group(2):
        changed += 1
        if CHECK:
            print(f"{os.path.relpath(readme, root)}: its Parameters block differs from `{exe} --print-config`;"
                  " run python3 scripts/readme_options.py")
            continue
        text = text[: m.start(2)] + out + text[m.end(2):]
        open(readme, "w").write(text)
        print("updated", os.path.relpath(readme, root))
if CHECK:
    sys.exit(1 if changed else 0)
print(f"{changed} README(s) updated")
