"""auvnav — SINS/DVL integrated navigation for autonomous underwater vehicles, from Python.

The engine is the Rust library ``auvnav`` (PyO3 extension ``auvnav._auvnav``); this package
adds what is Python's business: tables as numpy structured arrays (pandas DataFrames when
pandas is installed), and a PD0 decode as an ``xarray.Dataset`` when xarray is installed.

- :class:`Navigator`: the streaming navigation engine (IMU, DVL, depth, fixes in; solution,
  covariance and update records out), per event or in batch (:meth:`Navigator.run`);
- :func:`read_pd0`: a Teledyne RDI PD0 file's ensembles as numpy arrays, with the accounting;
- :func:`paper`, :func:`simulate`, :func:`compare`, :func:`identify`, :func:`process`,
  :func:`process_pd0`, :func:`process_waterlinked`: the jobs of the ``auvnav`` command, each
  returning an :class:`Outcome` (the ``summary.json`` dict, with its tables and files).

Errors: a bad value or an event the engine refuses is a ``ValueError`` with the message the
``auvnav`` command prints; a file that cannot be read is an ``OSError`` (``FileNotFoundError``
…). Long work runs with the GIL released; Ctrl-C interrupts a batch run.

Units: SI unless a name says otherwise (``lat_deg``, ``heading_deg``); body axes right,
forward, up; navigation frame east, north, up.
"""

from __future__ import annotations

import numpy as _np

from . import _auvnav
from ._auvnav import __version__

__all__ = [
    "Navigator", "read_pd0", "Pd0", "Outcome", "paper", "simulate", "compare", "identify", "process", "process_pd0",
    "process_waterlinked", "table", "structured", "__version__",
]


def table(columns, index=None):
    """A column dict ``{name: array or list of str}`` as a pandas DataFrame when pandas is
    installed, else as a numpy structured array (text columns as unicode strings)."""
    try:
        import pandas as pd
    except ImportError:
        pd = None
    if pd is not None:
        return pd.DataFrame({k: _np.asarray(v) for k, v in columns.items()})
    return structured(columns)


def structured(columns):
    """A column dict as a numpy structured array (one field per column, in order)."""
    cols = {k: _np.asarray(v) for k, v in columns.items()}
    n = len(next(iter(cols.values()))) if cols else 0
    dtype = []
    for k, v in cols.items():
        if v.dtype.kind in "US" or v.dtype == object:
            width = max((len(s) for s in v.tolist()), default=1) or 1
            dtype.append((k, f"U{width}"))
        else:
            dtype.append((k, v.dtype))
    out = _np.empty(n, dtype=dtype)
    for k, v in cols.items():
        out[k] = v
    return out


def _f64_rows(a, name, widths):
    """``a`` as a C-contiguous float64 2-D array with one of ``widths`` columns (None stays)."""
    if a is None:
        return None
    a = _np.ascontiguousarray(a, dtype=_np.float64)
    if a.ndim != 2 or a.shape[1] not in widths:
        cols = " or ".join(str(w) for w in widths)
        raise ValueError(f"`{name}` must be a 2-D array with {cols} columns, got shape {a.shape}")
    return a


class Navigator(_auvnav.Navigator):
    """The navigation engine (``auvnav::nav::Navigator``): feed it events in time order, read
    the solution when you want it.

    ``config`` is a process configuration (``process logs CONFIG.toml``, docs/formats.md)
    without its ``[logs]`` table, as a dict, a TOML string, or the path of a TOML file: ``earth``,
    ``[start]`` (``latitude``, ``longitude``, ``depth``, and ``alignment`` or
    ``heading``/``pitch``/``roll``), ``[imu]`` (``grade``, ``gyro``, ``accel``, ``max_gap``),
    ``[dvl]``, ``[depth_sensor]``, ``[initial]``, ``[filter]``. Quantities are unit strings
    (``"0.01 m/s"``). ``imu.rate`` and ``[logs]`` are refused (they describe a log file).

    With a given attitude the state is known at ``t0`` (default: the start of the first IMU
    sample's interval); with ``start.alignment`` the navigator aligns at rest over the first
    samples and navigates from the end of the window.
    """

    def records(self):
        """The update records produced since the last call (then forgotten): one row per
        aiding event with ``aid``, ``time_s``, ``t_state_s``, ``lag_s``, ``status``, ``nis``,
        ``innovation_1``, ``innovation_2`` (DVL: east, north m/s; fix: north, east m)."""
        return table(self._records())

    def run(self, imu, dvl=None, depth=None, fix=None, dvl_cov=None, fix_lever_arm=None):
        """Feed whole arrays, merged in time order, and return ``{"track", "records",
        "solution", "counts"}``.

        - ``imu``: (N, 8) rows ``t, dt, dtheta_x, dtheta_y, dtheta_z, dv_x, dv_y, dv_z``
          (s, s, rad, m/s; body right, forward, up);
        - ``dvl``: (M, 4) rows ``t, v_x, v_y, v_z`` (m/s, body frame); a row of NaN velocity is a
          ping without bottom lock; ``dvl_cov``: optional (M, 3, 3) covariances;
        - ``depth``: (K, 3) rows ``t, depth, sigma`` or (K, 2) rows ``t, depth`` (the
          configuration's ``depth_sensor.noise``);
        - ``fix``: (F, 6) rows ``t, lat_deg, lon_deg, var_north, var_east, cov_north_east`` (m²),
          the antenna at ``fix_lever_arm`` (body frame, m).

        At equal times the IMU sample goes first, then depth, DVL, fix. ``track`` has one row per
        aiding event (the columns of ``track.csv``, then ``aid``); ``records`` the update
        records. A row the engine refuses raises ``ValueError`` naming the array and row.
        """
        imu = _f64_rows(imu, "imu", (8,))
        dvl = _f64_rows(dvl, "dvl", (4,))
        depth = _f64_rows(depth, "depth", (2, 3))
        fix = _f64_rows(fix, "fix", (6,))
        if dvl_cov is not None:
            dvl_cov = _np.ascontiguousarray(dvl_cov, dtype=_np.float64)
        track, records = self._run(imu, dvl, dvl_cov, depth, fix, fix_lever_arm)
        return {
            "track": table(track),
            "records": table(records),
            "solution": self.solution(),
            "counts": self.counts(),
        }


class Pd0(dict):
    """A decoded PD0 file (a dict): ``ensembles`` (one row per checksum-valid ensemble),
    ``gga`` and ``vtg`` (GPS rows, with the index of their ensemble), ``config`` (the first
    ensemble's fixed leader) and ``accounting`` (the decoder's: bytes, ensembles, rejections
    by reason with byte offsets, data types, truncation). Tables are numpy structured arrays,
    or DataFrames with pandas; ``dataset`` is the ``xarray.Dataset`` (dolfyn's names) when
    xarray is installed, else None."""


def read_pd0(path, dataset=True, scan_limit=None):
    """Decode a Teledyne RDI PD0 file (``*.PD0``, ``*.000``, ``*.ENR`` …); returns a
    :class:`Pd0`. With ``dataset`` and xarray installed, ``result["dataset"]`` holds the
    bottom track and leaders with the names and attributes dolfyn gives them (``vel_bt``,
    ``dist_bt``, ``corr_bt``, ``amp_bt``, ``prcnt_gd_bt``, ``heading`` …). ``scan_limit``
    is ``auvnav pd0 --scan-limit``: the bytes without a checksum-valid ensemble after which
    the file is refused (``ValueError``), a data size with its unit (``"64 MiB"``) or
    ``"none"``; default 16 MiB."""
    ens, gga, vtg, config, accounting = _auvnav.read_pd0(path, scan_limit)
    out = Pd0(
        ensembles=table(ens),
        gga=table(gga),
        vtg=table(vtg),
        config=config,
        accounting=accounting,
        columns={"ensembles": ens, "gga": gga, "vtg": vtg},
        dataset=None,
    )
    if dataset:
        try:
            import xarray  # noqa: F401
        except ImportError:
            pass
        else:
            from ._xarray import pd0_dataset

            out["dataset"] = pd0_dataset(ens, gga, config)
    return out


class Outcome(dict):
    """What a job produced: the dict is its ``summary.json``; ``tables`` maps each CSV file's
    stem (``position_error``, ``track`` …) to its table (structured array or DataFrame),
    ``files`` the other text files (``track.geojson``, ``compare.md``) to their text."""

    tables: dict
    files: dict


def _outcome(raw):
    summary, tables, files = raw
    out = Outcome(summary)
    out.tables = {name: table(cols) for name, cols in tables.items()}
    out.files = dict(files)
    return out


def paper(**options):
    """``auvnav paper``: the seed paper's simulation with statistics. Options are the command's
    (``runs``, ``seed``, ``filter``, ``params``, ``noise``, ``precision``, ``discretisation``,
    ``case``, ``gate_probability``, ``tuning={…}``, ``monitor={…}`` …; the defaults are its
    defaults); an unknown option is a ``ValueError`` naming it. Tables: ``position_error``,
    ``diagnostics``."""
    return _outcome(_auvnav.paper(**options))


def simulate(scenario, **options):
    """``auvnav simulate``: ``scenario`` is a scenario file's path, its TOML text, or a dict of
    its tables; options ``runs``, ``seed``, ``filter``, ``jacobians``, ``monitor={…}``. Tables:
    ``nav`` (run 0), ``statistics`` (over the runs)."""
    return _outcome(_auvnav.simulate(scenario, **options))


def compare(**options):
    """``auvnav compare``: every filter on one case (``case``, ``runs``, ``seed`` …)."""
    return _outcome(_auvnav.compare(**options))


def identify(**options):
    """``auvnav identify``: noise identifiability of the seed's model."""
    return _outcome(_auvnav.identify(**options))


def process(config):
    """``auvnav process logs CONFIG.toml``: the configuration file's logs through the engine
    (paths relative to the file's folder). Tables: ``track``."""
    return _outcome(_auvnav.process(config))


def process_pd0(path, **options):
    """``auvnav process pd0 FILE``: DVL dead reckoning from a PD0 file against its GPS
    (options ``dr={…}``, ``max_speed``, ``max_gap``, ``scan_limit``). Tables: ``track``, ``gps_error``."""
    return _outcome(_auvnav.process_pd0(path, **options))


def process_waterlinked(path, **options):
    """``auvnav process waterlinked --file FILE``: DVL dead reckoning from a Water Linked
    recording (options ``dr={…}``, ``max_attitude_age``, ``max_gap``, ``scan_limit``). Tables: ``track``."""
    return _outcome(_auvnav.process_waterlinked(path, **options))
