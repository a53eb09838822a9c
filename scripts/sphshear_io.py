"""Read the HDF5 files of sphshear in Python: run files, sweep files and analysis files.

    import sys; sys.path.insert(0, "scripts")      # or copy this file next to your own script
    import sphshear_io

    with sphshear_io.RunFile("run.h5") as run:     # checks the root attribute schema = "sphshear-run/1"
        print(run.status, run.parameters["n_particles"], run.dimensionless["Re"])
        ts = run.timeseries()                      # {"step": ..., "strain": ..., "stress_kinetic": (n, 3, 3), ...}
        s = run.stress_series(normalised=True)     # S_kin, S_pot, S_diss, S_tot / Sigma_shear, P_tot / Sigma_stiff, ...
        if run.results is not None:                # None while the run is still running
            print(run.results["S_diss"], run.results["S_diss_stderr"])
        last = run.snapshot()                      # the last snapshot: arrays and attributes

The layouts are those of docs/hdf5-schema.md (`sphshear-run/1`), docs/sweep.md (`sphshear-sweep/1`) and
docs/analysis.md (`sphshear-analysis/1`). Attribute values come back as Python values: strings as `str`,
scalar numbers as `int` or `float`, array attributes as numpy arrays. Datasets come back as numpy arrays. A
dataset may carry a string attribute `units`; the `units()` methods return those that are present and never
require one. Names that a reader does not know are returned as they are, so files with objects added later
read the same way.

A file of another kind, or not an HDF5 file at all, raises `SchemaError` (a `ValueError`) with one line that
names the file and what it is. A file that a running `sphshear` holds open cannot be opened (HDF5 file
locking); `HDF5_USE_FILE_LOCKING=FALSE` in the environment gives a preview of it (docs/hdf5-schema.md, "Files
of a running run").

Needs numpy and h5py (Debian: python3-numpy, python3-h5py); runs under /usr/bin/python3.
"""
import math
import os

import h5py
import numpy as np

RUN_SCHEMA = "sphshear-run/1"
SWEEP_SCHEMA = "sphshear-sweep/1"
ANALYSIS_SCHEMA = "sphshear-analysis/1"
CHECKPOINT_SCHEMA = "sphshear-checkpoint/1"

_KINDS = {RUN_SCHEMA: "run file", SWEEP_SCHEMA: "sweep file", ANALYSIS_SCHEMA: "analysis file",
          CHECKPOINT_SCHEMA: "checkpoint file"}


class SchemaError(ValueError):
    """The file is not an HDF5 file, or not of the schema asked for. The message is one line."""


def value(v):
    """An attribute value as a Python value: bytes as str, numpy scalars (and arrays of one element) as int,
    float or str; other arrays unchanged."""
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.ndarray) and v.size == 1:
        v = v.reshape(())[()]
    if isinstance(v, np.generic):
        v = v.item()
        return v.decode() if isinstance(v, bytes) else v
    return v


def attrs(obj):
    """All attributes of an h5py group, dataset or file as a dict of Python values (see value())."""
    return {k: value(v) for k, v in obj.attrs.items()}


def units(obj):
    """The `units` attribute of a dataset as a str, or None when it has none."""
    if "units" not in obj.attrs:
        return None
    return str(value(obj.attrs["units"]))


def datasets(group, names=None):
    """The datasets directly in an h5py group as {name: numpy array} (all of them, or those of `names` that
    are present; subgroups are left out)."""
    out = {}
    for k in (group.keys() if names is None else names):
        if k in group and isinstance(group[k], h5py.Dataset):
            out[k] = group[k][()]
    return out


def dataset_units(group):
    """{name: units} of the datasets directly in an h5py group that carry a `units` attribute."""
    out = {}
    for k, obj in group.items():
        if isinstance(obj, h5py.Dataset):
            u = units(obj)
            if u is not None:
                out[k] = u
    return out


def schema_of(path):
    """The root attribute `schema` of an HDF5 file as a str ("" when it has none). Raises SchemaError when the
    file is not an HDF5 file, and OSError (with HDF5's message) when it cannot be opened otherwise, e.g.
    while a run holds it locked."""
    with _open(path) as f:
        return str(value(f.attrs["schema"])) if "schema" in f.attrs else ""


def _open(path):
    if not os.path.exists(path):
        raise FileNotFoundError(f"{path}: no such file")
    if os.path.isfile(path) and not h5py.is_hdf5(path):
        raise SchemaError(f"{path} is not an HDF5 file")
    return h5py.File(path, "r")


class _File:
    """An open file of one schema; use as a context manager or call close()."""

    schema = None

    def __init__(self, path, check_schema=True):
        self.path = path
        self.h5 = _open(path)
        try:
            self.attrs = attrs(self.h5)
            found = str(self.attrs.get("schema", ""))
            if check_schema and found != self.schema:
                what = _KINDS.get(found, f"a file of schema '{found}'" if found else "a file without a schema")
                if found in _KINDS:
                    what = "a sphshear " + what
                raise SchemaError(f"{path} is not a sphshear {_KINDS[self.schema]} (schema '{self.schema}'): "
                                  f"it is {what}")
        except BaseException:
            self.h5.close()
            raise

    def close(self):
        self.h5.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _group_attrs(self, name):
        return attrs(self.h5[name]) if name in self.h5 else {}

    def units(self, group):
        """{dataset name: units} for the datasets of `group` (e.g. "timeseries") that carry a `units`
        attribute; empty when none does or the group is absent."""
        return dataset_units(self.h5[group]) if group in self.h5 else {}


class RunFile(_File):
    """A run file of `sphshear run` (schema sphshear-run/1, docs/hdf5-schema.md).

    Attributes read at open, as dicts of Python values: `attrs` (root: schema, code_version, input_toml,
    status, ...), `parameters`, `dimensionless`, `packing` (empty when absent), `results` (None while the run
    has not completed: the group is written at the end).
    """

    schema = RUN_SCHEMA

    def __init__(self, path, check_schema=True):
        super().__init__(path, check_schema)
        self.parameters = self._group_attrs("parameters")
        self.dimensionless = self._group_attrs("dimensionless")
        self.packing = self._group_attrs("packing")
        self.results = self._group_attrs("results") if "results" in self.h5 else None

    @property
    def status(self):
        """"running", "complete" or "failed: <reason>"."""
        return str(self.attrs.get("status", ""))

    @property
    def complete(self):
        return self.status == "complete"

    @property
    def pre_strain(self):
        """The pre-shear (0 in files written before it existed)."""
        return float(self.parameters.get("pre_strain", 0.0))

    @property
    def total_strain(self):
        return float(self.parameters["total_strain"])

    def averaging_window(self):
        """(first, last) strain of the averaging window: /results averaging_start_strain when the run has
        results, else pre_strain + total_strain / 2 as the run will use; last = pre_strain + total_strain."""
        end = self.pre_strain + self.total_strain
        if self.results is not None and "averaging_start_strain" in self.results:
            return float(self.results["averaging_start_strain"]), end
        return self.pre_strain + 0.5 * self.total_strain, end

    def results_datasets(self):
        """The datasets of /results (the mean stress tensors, 3 x 3), {} when there is no /results."""
        return datasets(self.h5["results"]) if "results" in self.h5 else {}

    def timeseries(self, names=None):
        """The /timeseries datasets as {name: numpy array}, one row per stress sample (all of them, or those
        of `names` that are present). `strain`, `step`, `time` are (n,), the stress tensors (n, 3, 3).
        Rows after the first whose step does not increase are left out: a run killed while it wrote a batch
        can leave rows at the end that read as the fill value (docs/hdf5-schema.md, "Files of a running
        run")."""
        if "timeseries" not in self.h5:
            return {}
        out = datasets(self.h5["timeseries"], names)
        step = self.h5["timeseries"]["step"][:]
        bad = np.nonzero(np.diff(step) <= 0)[0]
        if len(bad):
            keep = int(bad[0]) + 1
            out = {k: v[:keep] for k, v in out.items()}
        return out

    def stress_series(self, normalised=False):
        """The shear stresses and the pressure per sample, from /timeseries, with the signs of
        docs/hdf5-schema.md: S_kind = -sigma^kind_xz (Cauchy sign), S_tot of the summed tensor, P_tot =
        tr(sigma^tot)/3, and the mean density `rho`. With normalised=True the S are divided by
        Sigma_shear, P_tot by Sigma_stiff and rho by rho0. Also returns `strain` and `step`."""
        ts = self.timeseries(["step", "strain", "stress_kinetic", "stress_potential", "stress_dissipative",
                              "density_mean"])
        kin, pot, diss = ts["stress_kinetic"], ts["stress_potential"], ts["stress_dissipative"]
        tot = kin + pot + diss
        shear = float(self.dimensionless["Sigma_shear"]) if normalised else 1.0
        stiff = float(self.dimensionless["Sigma_stiff"]) if normalised else 1.0
        rho0 = float(self.parameters["rho0"]) if normalised else 1.0
        out = {"step": ts["step"], "strain": ts["strain"]}
        if normalised:
            out.update(S_kin=-kin[:, 0, 2] / shear, S_pot=-pot[:, 0, 2] / shear, S_diss=-diss[:, 0, 2] / shear,
                       S_tot=-tot[:, 0, 2] / shear,
                       P_tot=np.trace(tot, axis1=1, axis2=2) / 3.0 / stiff)
        else:
            out.update(S_kin=-kin[:, 0, 2], S_pot=-pot[:, 0, 2], S_diss=-diss[:, 0, 2], S_tot=-tot[:, 0, 2],
                       P_tot=np.trace(tot, axis1=1, axis2=2) / 3.0)
        if "density_mean" in ts:
            out["rho"] = ts["density_mean"] / rho0 if normalised else ts["density_mean"]
        return out

    def snapshot_steps(self):
        """The steps of the stored snapshots, ascending."""
        if "snapshots" not in self.h5:
            return []
        return sorted(int(k) for k in self.h5["snapshots"].keys())

    def snapshot(self, step=None):
        """One snapshot as a dict: its datasets (position, velocity, acceleration (N, 3); density,
        pressure (N); the three stress tensors (3, 3)) and its attributes (step, time, strain,
        lees_edwards_offset). step=None gives the last one; KeyError when there is no such snapshot."""
        steps = self.snapshot_steps()
        if not steps:
            raise KeyError(f"{self.path}: no snapshots")
        if step is None:
            step = steps[-1]
        name = f"{int(step):010d}"
        if name not in self.h5["snapshots"]:
            raise KeyError(f"{self.path}: no snapshot of step {step} (steps: {steps})")
        g = self.h5["snapshots"][name]
        out = datasets(g)
        out.update(attrs(g))
        return out

    def structure(self):
        """/structure as a dict of its datasets (step, strain, layer_order, Q6_global, g_r, ...) and its
        attributes (r_max, bins, q6_cutoff), or None when the file has none."""
        if "structure" not in self.h5:
            return None
        out = datasets(self.h5["structure"])
        out.update(attrs(self.h5["structure"]))
        return out


class SweepFile(_File):
    """The sweep file of `sphshear sweep` (schema sphshear-sweep/1, docs/sweep.md). `attrs` holds the root
    attributes (name, tier, updated_utc, base_input_toml, ...)."""

    schema = SWEEP_SCHEMA

    @property
    def directory(self):
        return os.path.dirname(os.path.abspath(self.path))

    @property
    def n_classes(self):
        """Rows of /classes (NaN when the file has no /classes/Re)."""
        if "classes" in self.h5 and "Re" in self.h5["classes"]:
            return len(self.h5["classes"]["Re"])
        return float("nan")

    def classes(self):
        """The datasets of /classes (one row per class id), without the per-seed group."""
        return datasets(self.h5["classes"]) if "classes" in self.h5 else {}

    def class_seeds(self):
        """The datasets of /classes/seeds (n_classes x seeds), {} when absent."""
        if "classes" in self.h5 and "seeds" in self.h5["classes"]:
            return datasets(self.h5["classes"]["seeds"])
        return {}

    def members(self):
        """The datasets of /members (one row per kept grid combination)."""
        return datasets(self.h5["members"]) if "members" in self.h5 else {}

    def run_file(self, class_id, seed_column=0):
        """The path of the run file of a class's seed (column `seed_column` of /classes/seeds), joined to the
        sweep file's directory; None when the class has none (outside the tier)."""
        a = self._group_attrs("classes")
        name = f"run_file_{int(class_id):03d}_seed{int(seed_column):02d}"
        rel = a.get(name, a.get(f"run_file_{int(class_id):03d}") if seed_column == 0 else None)
        if not rel:
            return None
        return os.path.join(self.directory, rel)


class AnalysisFile(_File):
    """The analysis file of `sphshear analyze` (schema sphshear-analysis/1, docs/analysis.md). `attrs` holds
    the root attributes (source, laws_source, branch, ...); `fits_attrs` those of /fits itself (the notes
    note_<law> of laws that were not fitted)."""

    schema = ANALYSIS_SCHEMA

    def __init__(self, path, check_schema=True):
        super().__init__(path, check_schema)
        self.fits_attrs = self._group_attrs("fits")

    def points(self):
        """The per-class points, /points, as {name: array} ({} when absent)."""
        return datasets(self.h5["points"]) if "points" in self.h5 else {}

    def seed_points(self):
        """The per-seed points, /seed_points, or None when the file has none."""
        return datasets(self.h5["seed_points"]) if "seed_points" in self.h5 else None

    def branches(self):
        """The branch points, /branches, or None when the file has none."""
        return datasets(self.h5["branches"]) if "branches" in self.h5 else None

    def fits(self):
        """{law: attributes} of the groups under /fits (eq16 ... eq19, threshold), as present."""
        if "fits" not in self.h5:
            return {}
        return {k: attrs(g) for k, g in self.h5["fits"].items() if isinstance(g, h5py.Group)}


def open_file(path):
    """Opens a file of any of the three schemas as RunFile, SweepFile or AnalysisFile, by its schema."""
    found = schema_of(path)
    for cls in (RunFile, SweepFile, AnalysisFile):
        if found == cls.schema:
            return cls(path)
    raise SchemaError(f"{path} is not a sphshear run, sweep or analysis file (schema '{found}')")


def write_figure(fig, stem, formats=("pdf", "png"), dpi=200, **savefig_kw):
    """Writes a matplotlib figure as STEM.FORMAT for each format (e.g. pdf, svg, png) and returns the paths.
    PDF and SVG are written without a creation date and SVG with fixed element ids, so that the same input
    gives the same bytes. `dpi` applies to raster formats (PNG)."""
    import matplotlib

    paths = []
    for fmt in formats:
        path = f"{stem}.{fmt}"
        kw = dict(savefig_kw)
        if fmt == "pdf":
            kw["metadata"] = {"CreationDate": None}
        elif fmt == "svg":
            kw["metadata"] = {"Date": None}
        with matplotlib.rc_context({"svg.hashsalt": "sphshear"}):
            fig.savefig(path, format=fmt, dpi=dpi, **kw)
        paths.append(path)
    return paths


def finite(v):
    """True for an int or float that is finite."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
