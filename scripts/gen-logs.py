#!/usr/bin/env python3
"""Write an at-rest 100 Hz IMU log of N rows, a 1 Hz DVL log and their configuration into DIR
(the logs behind docs/performance.md "Bounded memory"): python3 scripts/gen-logs.py N DIR [EVERY]:
a DVL row every EVERY IMU rows (default 100: 1 Hz; 1: 100 Hz, as many DVL rows as IMU rows).

Options for logs of a given size (docs/performance.md "The DVL log and the outputs"):
  --dvl-rows M   instead, M DVL rows evenly over the IMU log, with 4 beam columns and one row
                 in a hundred with bottom lock (every row is a DVL epoch, the run stays cheap);
                 ~70 bytes a row: M = 15e6 is a 1 GiB DVL log;
  --usbl-rows K  also a USBL fix log `usbl.csv` of K fixes evenly over the IMU log after its
                 first 10 s, at the start position with sigma 1 m (~48 bytes a row: K = 2.2e7
                 is a 1 GiB fix log)."""
import argparse, math, os
ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
ap.add_argument('n', type=int)
ap.add_argument('out')
ap.add_argument('every', type=int, nargs='?', default=100)
ap.add_argument('--dvl-rows', type=float)
ap.add_argument('--usbl-rows', type=float)
a = ap.parse_args()
n, out, every = a.n, a.out, a.every
os.makedirs(out, exist_ok=True)
with open(out+'/imu.csv', 'w') as f:
    f.write("# frame = rfu\n# angular_rate_unit = rad/s\n# specific_force_unit = m/s^2\ntime_s,wx,wy,wz,fx,fy,fz\n")
    for k in range(n):
        t = k*0.01
        f.write("%.2f,%.6f,0,0.0001,%.5f,0,9.7934\n" % (t, 1e-5*math.sin(t*0.01), 0.01*math.sin(t*0.05)))
interval = every * 0.01 if every != 100 else 1
with open(out+'/dvl.csv', 'w', buffering=1 << 20) as f:
    if a.dvl_rows:
        m = int(a.dvl_rows)
        dt = n * 0.01 / m
        interval = dt
        f.write("# frame = rfu\n# velocity_unit = m/s\ntime_s,vx,vy,vz,valid,beam1,beam2,beam3,beam4\n")
        for k in range(1, m):
            f.write("%.6f,0.0000,0.0000,0.0000,%d,0.0000,0.0000,0.0000,0.0000\n" % (k*dt, k % 100 == 0))
    else:
        f.write("# frame = rfu\n# velocity_unit = m/s\ntime_s,vx,vy,vz,valid\n")
        for k in range(1, n//every):
            if every == 100:
                f.write("%d.0,0,%.4f,0,1\n" % (k, 0.0))
            else:
                f.write("%.2f,0,%.4f,0,1\n" % (k*every*0.01, 0.0))
usbl = ''
if a.usbl_rows:
    kf = int(a.usbl_rows)
    t0, t1 = 10.0, n * 0.01
    dt = (t1 - t0) / kf
    with open(out+'/usbl.csv', 'w', buffering=1 << 20) as f:
        f.write("# angle_unit = deg\n# length_unit = m\ntime_s,lat,lon,sigma_north,sigma_east\n")
        for k in range(kf):
            f.write("%.6f,30.0000000000,120.0000000000,1,1\n" % (t0 + k*dt))
    usbl = 'usbl = "usbl.csv"\n'
open(out+'/config.toml', 'w').write('''
earth = "wgs84"
[logs]
imu = "imu.csv"
dvl = "dvl.csv"
%s[start]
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
''' % (usbl, interval))
