#!/usr/bin/env python3
"""Writes config/flights/swarm/heliN.yaml (N = 1..20): short flights for the
swarm-20 mission. Vehicle N takes off on a ring of 90 m radius around the
urban block at angle 18 deg * (N - 1), climbs to 9-13.5 m (four layers), flies
in to 80 m and along the ring for a tenth of a turn (~50 m at 5 m/s), lands."""
import math
import os

root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
out = os.path.join(root, "config", "flights", "swarm")
os.makedirs(out, exist_ok=True)
for n in range(1, 21):
    a = math.radians(18.0 * (n - 1))
    alt = 9.0 + 1.5 * ((n - 1) % 4)
    sx, sy = 90 * math.cos(a), 90 * math.sin(a)
    wx, wy = 80 * math.cos(a), 80 * math.sin(a)
    yaw = (math.degrees(a) + 180.0) % 360.0  # facing the block
    with open(os.path.join(out, f"heli{n}.yaml"), "w") as f:
        f.write(f"# swarm-20 vehicle {n} (scripts/gen_swarm_flights.py): ring start at {18 * (n - 1)} deg\n")
        f.write(f"name: swarm heli{n}\n")
        f.write(f"start: [{sx:.2f}, {sy:.2f}, -1.0]\n")
        f.write(f"start_yaw_deg: {yaw:.1f}\n")
        f.write("max_accel_mps2: 2.0\n")
        f.write("steps:\n")
        f.write(f"  - takeoff: {{altitude_m: {alt:.1f}, speed_mps: 3}}\n")
        f.write(f"  - waypoint: {{ned: [{wx:.2f}, {wy:.2f}, {-alt:.1f}], speed_mps: 4}}\n")
        f.write(f"  - orbit: {{center: [0, 0], radius_m: 80, speed_mps: 5, turns: 0.1, clockwise: true}}\n")
        f.write("  - land: {speed_mps: 3}\n")
        f.write(f"nav_noise: {{position_sigma_m: 0.02, attitude_sigma_rad: 0.001, seed: {100 + n}}}\n")
print("wrote 20 flights to", os.path.relpath(out, root))
