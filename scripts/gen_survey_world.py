#!/usr/bin/env python3
"""Writes config/worlds/survey-2mile.yaml and config/flights/survey-2mile.yaml:
a 3.3 km street running north with buildings on both sides (every ~35 m,
8-20 m tall, 12-20 m from the street's centre line, at slight angles), and a
survey flight down it at 9 m and 8 m/s: 3.2 km (2 miles) at the thesis'
500 Hz laser, about 7 minutes (~200 000 samples)."""
import os
import random

root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
rng = random.Random(2)
lines = [
    "# A 3.3 km street running north (scripts/gen_survey_world.py): buildings on both",
    "# sides every ~35 m, for the 2-mile survey benchmark (docs/benchmarks.md). NED metres.",
    "name: survey street 2 miles",
    "seed: 2",
    "area: {north: [-60, 3340], east: [-60, 60]}",
    "ground: {down: 0.0}",
    "buildings:",
]
n = 0
north = -20.0
while north < 3300:
    for side in (-1, 1):
        length = rng.uniform(14, 26)
        width = rng.uniform(8, 14)
        height = rng.uniform(8, 20)
        east = side * (rng.uniform(12, 20) + width / 2)
        yaw = rng.uniform(-8, 8)
        kind = "office" if height > 14 else "warehouse"
        lines.append(f"  - {{name: b{n}, center: [{north + rng.uniform(-4, 4):.1f}, {east:.1f}], "
                     f"size: [{length:.1f}, {width:.1f}, {height:.1f}], yaw_deg: {yaw:.1f}, kind: {kind}}}")
        n += 1
    north += rng.uniform(30, 40)
open(os.path.join(root, "config", "worlds", "survey-2mile.yaml"), "w").write("\n".join(lines) + "\n")
flight = """# The 2-mile survey (scripts/gen_survey_world.py): down the street of
# config/worlds/survey-2mile.yaml at 9 m and 8 m/s, 3.2 km, then land.
name: survey 2 miles
start: [0, 0, -1.0]
start_yaw_deg: 0
max_accel_mps2: 2.0
steps:
  - takeoff: {altitude_m: 9, speed_mps: 2}
  - waypoint: {ned: [3200, 0, -9], speed_mps: 8}
  - land: {speed_mps: 2}
nav_noise: {position_sigma_m: 0.03, attitude_sigma_rad: 0.002, seed: 3200}
"""
open(os.path.join(root, "config", "flights", "survey-2mile.yaml"), "w").write(flight)
print(f"wrote {n} buildings and the flight")
