#!/usr/bin/env python3
"""Write an at-rest 100 Hz IMU log of N rows, a 1 Hz DVL log and their configuration into DIR
(the logs behind docs/performance.md "Bounded memory"): python3 scripts/gen-logs.py N DIR [EVERY]:
a DVL row every EVERY IMU rows (default 100: 1 Hz; 1: 100 Hz, as many DVL rows as IMU rows)."""
import sys, math
n=int(sys.argv[1]); out=sys.argv[2]; every=int(sys.argv[3]) if len(sys.argv) > 3 else 100
import os; os.makedirs(out, exist_ok=True)
with open(out+'/imu.csv','w') as f:
    f.write("# frame = rfu\n# angular_rate_unit = rad/s\n# specific_force_unit = m/s^2\ntime_s,wx,wy,wz,fx,fy,fz\n")
    for k in range(n):
        t=k*0.01
        f.write("%.2f,%.6f,0,0.0001,%.5f,0,9.7934\n"%(t, 1e-5*math.sin(t*0.01), 0.01*math.sin(t*0.05)))
with open(out+'/dvl.csv','w') as f:
    f.write("# frame = rfu\n# velocity_unit = m/s\ntime_s,vx,vy,vz,valid\n")
    for k in range(1, n//every):
        if every == 100:
            f.write("%d.0,0,%.4f,0,1\n"%(k, 0.0))
        else:
            f.write("%.2f,0,%.4f,0,1\n"%(k*every*0.01, 0.0))
open(out+'/config.toml','w').write('''
earth = "wgs84"
[logs]
imu = "imu.csv"
dvl = "dvl.csv"
[start]
latitude = "30 deg"
longitude = "120 deg"
depth = "0 m"
heading = "0 deg"
pitch = "0 deg"
roll = "0 deg"
[imu]
grade = "navigation-grade"
rate = "100 Hz"
[dvl]
interval = "%s s"
offset_sigma = "0.003 m/s"
offset_correlation_time = "5 min"
drift_angle_sigma = "0.05 deg"
drift_angle_correlation_time = "5 min"
scale_factor_sigma = "0.002"
noise_sigma = "0.01 m/s"
[initial]
position = "0 m"
velocity = "0 m/s"
attitude = "0.01 deg"
''' % (every * 0.01 if every != 100 else 1))
