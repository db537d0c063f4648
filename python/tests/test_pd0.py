"""auvnav.read_pd0 against independent decodes of the shared recordings: the `auvnav pd0`
command's CSV (the CLI's own writer), and dolfyn 1.3.0's decode (`*.dolfyn-bt.csv` beside the
files in ../shared/data/pd0/, made by dolfyn.read)."""

import csv
import datetime as dt
import io

import numpy as np
import pytest

import auvnav
from conftest import PD0_DIR, cargo, needs_pd0, pd0_files


def iso_seconds(s):
    """Seconds since 1970 of `YYYY-MM-DDThh:mm:ss[.f…]` (any number of decimals, no zone)."""
    whole, _, frac = s.partition(".")
    t = dt.datetime.strptime(whole, "%Y-%m-%dT%H:%M:%S").replace(tzinfo=dt.timezone.utc).timestamp()
    return t + (float("0." + frac) if frac else 0.0)


def col(p, name):
    return np.asarray(p["columns"]["ensembles"][name])


@needs_pd0
@pytest.mark.parametrize("path", pd0_files(), ids=lambda p: p.name)
def test_values_equal_the_cli_decode(path):
    # Oracle: `auvnav pd0 FILE` (CSV on stdout, printed to the digits of each column).
    out, _, _ = cargo("pd0", str(path))
    rows = list(csv.DictReader(io.StringIO(out)))
    p = auvnav.read_pd0(path, dataset=False)
    assert len(rows) == len(col(p, "ensemble")) == p["accounting"]["ensembles"]
    if not rows:
        return
    assert [int(r["ensemble"]) for r in rows] == col(p, "ensemble").tolist()
    assert [int(r["byte_offset"]) for r in rows] == col(p, "byte_offset").tolist()
    assert [r["frame"] for r in rows] == col(p, "frame").tolist()
    assert [int(r["gps_fixes"]) for r in rows] == col(p, "gps_fixes").tolist()
    for name, digits in [("heading_deg", 2), ("pitch_deg", 2), ("roll_deg", 2), ("depth_m", 1), ("temperature_c", 2), ("sound_speed_mps", 0)] + [
        (f"bt_v{k}_mps", 3) for k in range(1, 5)
    ] + [(f"bt_r{k}_m", 2) for k in range(1, 5)]:
        cli = np.array([float(r[name]) if r[name] != "" else np.nan for r in rows])
        ours = col(p, name)
        assert np.array_equal(np.isnan(cli), np.isnan(ours)), name
        ok = ~np.isnan(cli)
        assert np.all(np.abs(cli[ok] - ours[ok]) <= 0.5 * 10.0 ** -digits + 1e-9), name
    # Times: the CLI's ISO text against our epoch seconds.
    iso = [iso_seconds(r["time"]) for r in rows]
    assert np.allclose(iso, col(p, "time"), rtol=0, atol=1e-6)


def dolfyn_reference(path):
    ref = path.with_name(path.stem + ".dolfyn-bt.csv")
    if not ref.exists():
        pytest.skip(f"no dolfyn decode beside {path.name}")
    lines = [l for l in ref.read_text().splitlines() if not l.startswith("#")]
    return list(csv.DictReader(lines))


HEADING_OFFSET = {"winriver01.PD0": 8.28}


@needs_pd0
@pytest.mark.parametrize("path", [p for p in pd0_files() if p.with_name(p.stem + ".dolfyn-bt.csv").exists()], ids=lambda p: p.name)
def test_values_equal_dolfyns_decode(path):
    # Oracle: dolfyn 1.3.0's decode of the same file (float32; −32.768 marks an invalid
    # bottom-track velocity, which is NaN here).
    ref = [r for r in dolfyn_reference(path) if r.get("time_utc")]
    p = auvnav.read_pd0(path, dataset=False)
    # dolfyn drops the last ensemble or two of a WinRiver II file; the ones it has are ours,
    # in order, from the first.
    n = len(ref)
    assert n <= len(col(p, "ensemble")) <= n + 2
    t_ref = np.array([iso_seconds(r["time_utc"]) for r in ref])
    assert np.allclose(t_ref, col(p, "time")[:n], rtol=0, atol=2e-3)
    for ours, theirs, tol in [("heading_deg", "heading_deg", 1e-4), ("pitch_deg", "pitch_deg", 1e-4), ("roll_deg", "roll_deg", 1e-4)] + [
        (f"bt_v{k}_mps", f"btv{k}_mps", 1e-6) for k in range(1, 5)
    ] + [(f"bt_r{k}_m", f"btr{k}_m", 1e-4) for k in range(1, 5)]:
        d = np.array([float(r[theirs]) for r in ref])
        o = col(p, ours)[:n]
        if ours == "heading_deg":
            # shared/data/README.md, caveat 2: dolfyn added a declination of +8.28° to
            # winriver01's heading.
            o = np.mod(o + HEADING_OFFSET.get(path.name, 0.0), 360.0)
        if theirs.startswith("btv"):
            d[np.isclose(d, -32.768)] = np.nan
        same_nan = np.isnan(d) == np.isnan(o)
        assert same_nan.all(), (ours, np.flatnonzero(~same_nan)[:5])
        ok = ~np.isnan(d)
        assert np.allclose(d[ok], o[ok], rtol=1e-6, atol=tol), ours
    # GPS: every fix dolfyn kept is one of ours (same UTC time of day, position to float32).
    gga = p["columns"]["gga"]
    tod, lat, lon = (np.asarray(gga[k]) for k in ("utc_seconds_of_day", "lat_deg", "lon_deg"))
    fixes = [r for r in dolfyn_reference(path) if r.get("gps_time_utc")]
    for r in fixes:
        h, m, sec = r["gps_time_utc"][11:].split(":")
        t = int(h) * 3600 + int(m) * 60 + float(sec)
        hit = (np.abs(tod - t) < 2e-3) & (np.abs(lat - float(r["lat_deg"])) < 1e-5) & (np.abs(lon - float(r["lon_deg"])) < 1e-5)
        assert hit.any(), r
    if path.name.startswith(("winriver", "RiverPro")):
        assert fixes, "the reference has GPS"


@needs_pd0
def test_accounting_and_dataset():
    path = PD0_DIR / "RDI_withBT.000"
    p = auvnav.read_pd0(path)
    acc = p["accounting"]
    assert acc["bytes_total"] == path.stat().st_size
    assert acc["ensembles"] == len(p["ensembles"])
    assert set(acc) >= {"bytes_skipped", "rejected", "false_headers", "data_types", "rejections", "truncated"}
    assert p["config"]["n_beams"] == 4
    ds = p["dataset"]
    xr = pytest.importorskip("xarray")
    assert isinstance(ds, xr.Dataset)
    assert ds["vel_bt"].dims == ("dir", "time") and ds["dist_bt"].dims == ("beam", "time")
    assert ds["vel_bt"].attrs["units"] == "m s-1" and ds["heading"].attrs["standard_name"] == "platform_orientation"
    assert ds.attrs["inst_make"] == "TRDI" and ds.attrs["coord_sys"] in ("earth", "inst", "ship", "beam")
    assert np.array_equal(ds["vel_bt"].values[0], col(p, "bt_v1_mps"), equal_nan=True)
    assert ds["time"].dtype.kind == "M"


def test_missing_and_empty_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="cannot read PD0 file /nonexistent.PD0"):
        auvnav.read_pd0("/nonexistent.PD0")
    with pytest.raises(IsADirectoryError):
        auvnav.read_pd0(tmp_path)
    # Oracle: `auvnav pd0` on the same file without a valid ensemble (exit 2, its message).
    junk = tmp_path / "junk.PD0"
    junk.write_bytes(b"\x7f\x7f" + bytes(range(200)))
    _, err, code = cargo("pd0", str(junk), check=False)
    assert code == 2
    with pytest.raises(ValueError) as e:
        auvnav.read_pd0(junk)
    assert err.strip() == "auvnav: error: " + str(e.value)


@needs_pd0
def test_scan_limit_is_the_commands(tmp_path):
    # Oracle: `auvnav pd0 --scan-limit` on the same file (its exit code and message), and the
    # recording's own decode: 2 MiB of zeros, then a real recording.
    path = pd0_files()[0]
    f = tmp_path / "late.PD0"
    f.write_bytes(bytes(2 << 20) + path.read_bytes())
    _, err, code = cargo("pd0", "--scan-limit", "1 MiB", str(f), check=False)
    assert code == 2
    with pytest.raises(ValueError) as e:
        auvnav.read_pd0(f, scan_limit="1 MiB")
    assert err.strip() == "auvnav: error: " + str(e.value)
    assert "1048576 bytes" in str(e.value)
    whole = auvnav.read_pd0(path, dataset=False)
    late = auvnav.read_pd0(f, dataset=False)
    assert len(late["columns"]["ensembles"]["ensemble"]) == len(whole["columns"]["ensembles"]["ensemble"])
    with pytest.raises(ValueError, match="--scan-limit"):
        auvnav.read_pd0(f, scan_limit="1 m")
