#!/usr/bin/env python3
"""Tests of the Python scripts: the reader scripts/sphshear_io.py, scripts/plot_run.py, and the figure
outputs of scripts/plot_structure.py and scripts/plot_figures.py.

    /usr/bin/python3 tests/python/test_scripts.py [SPHSHEAR_EXE] [unittest options]
    SPHSHEAR_EXE=build/openmp/sphshear /usr/bin/python3 tests/python/test_scripts.py

It makes one small run file with the sphshear binary (N = 6^3 = 216, a pre-shear to strain 0.5 and a
measured strain of 2; a few seconds on 2 cores) in a temporary directory, and reads it back. The binary is
the first argument, or $SPHSHEAR_EXE, or build/openmp/sphshear of the source tree. The sweep and analysis
files read are those of the fuzzing corpus (tests/fuzz-corpus/hdf5). CTest runs it as python.scripts.
"""
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPTS = os.path.join(ROOT, "scripts")
CORPUS = os.path.join(ROOT, "tests", "fuzz-corpus", "hdf5")
sys.path.insert(0, SCRIPTS)

import h5py  # noqa: E402
import numpy as np  # noqa: E402

import sphshear_io  # noqa: E402

EXE = None
N_PER_SIDE = 6
PRE_STRAIN = 0.5
TOTAL_STRAIN = 2.0
ENV = dict(os.environ, OMP_PROC_BIND="false", MPLBACKEND="Agg")


def script(name, *args):
    """Runs scripts/NAME with the same Python; returns the CompletedProcess (text)."""
    return subprocess.run([sys.executable, os.path.join(SCRIPTS, name), *args], capture_output=True, text=True,
                          env=ENV, timeout=120)


def nonempty(path, magic):
    with open(path, "rb") as f:
        head = f.read(512)
    return os.path.getsize(path) > 1000 and magic in head


class Scripts(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory(prefix="sphshear-test-scripts-")
        cls.dir = cls.tmp.name
        cls.run_path = os.path.join(cls.dir, "run.h5")
        r = subprocess.run([EXE, "run", "--set", f"particles.n_per_side={N_PER_SIDE}",
                            "--set", f"shear.pre_strain={PRE_STRAIN}", "--set", f"shear.total_strain={TOTAL_STRAIN}",
                            "--set", "output.file=run.h5", "--progress", "none"],
                           cwd=cls.dir, capture_output=True, text=True, env=ENV, timeout=300)
        if r.returncode != 0:
            raise RuntimeError(f"sphshear run failed ({r.returncode}): {r.stderr.strip()}")
        # A file of a run still running: the finished one without /results and with status "running"; its
        # stress datasets carry a `units` attribute (as a variable-length and a fixed-length string).
        cls.running_path = os.path.join(cls.dir, "running.h5")
        shutil.copy(cls.run_path, cls.running_path)
        with h5py.File(cls.running_path, "r+") as f:
            del f["results"]
            f.attrs["status"] = "running"
            f["timeseries/stress_kinetic"].attrs["units"] = "Pa"
            f["timeseries/density_mean"].attrs["units"] = np.bytes_(b"kg/m^3")
        # An HDF5 file that is not a run file.
        cls.other_path = os.path.join(cls.dir, "other.h5")
        with h5py.File(cls.other_path, "w") as f:
            f.attrs["schema"] = "something-else/1"
            f.create_dataset("x", data=np.arange(3.0))

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    # ---- the reader ---------------------------------------------------------------------------------------

    def test_run_file_attributes(self):
        with sphshear_io.RunFile(self.run_path) as run:
            self.assertEqual(run.attrs["schema"], "sphshear-run/1")
            self.assertEqual(run.status, "complete")
            self.assertTrue(run.complete)
            self.assertIsInstance(run.attrs["input_toml"], str)
            p = run.parameters
            self.assertEqual(p["n_per_side"], N_PER_SIDE)
            self.assertEqual(p["n_particles"], N_PER_SIDE ** 3)
            self.assertIsInstance(p["n_particles"], int)
            self.assertEqual(p["pre_strain"], PRE_STRAIN)
            self.assertEqual(p["total_strain"], TOTAL_STRAIN)
            self.assertEqual(run.pre_strain, PRE_STRAIN)
            self.assertEqual(run.total_strain, TOTAL_STRAIN)
            self.assertEqual(run.dimensionless["Sigma_shear"], p["shear_rate"] * p["eta0"])
            self.assertIn("resting_pressure", run.packing)
            self.assertIsNotNone(run.results)
            self.assertEqual(run.results["averaging_start_strain"], PRE_STRAIN + TOTAL_STRAIN / 2)
            self.assertEqual(run.averaging_window(), (PRE_STRAIN + TOTAL_STRAIN / 2, PRE_STRAIN + TOTAL_STRAIN))
            self.assertIn(run.results["arrangement"], ("layered", "disordered", "unknown"))
            tensors = run.results_datasets()
            self.assertEqual(tensors["stress_kinetic_mean"].shape, (3, 3))

    def test_timeseries(self):
        with sphshear_io.RunFile(self.run_path) as run:
            ts = run.timeseries()
            n = len(ts["strain"])
            self.assertGreater(n, 10)
            for name in ("step", "time", "strain", "density_mean", "pressure_eos_mean", "kinetic_energy_peculiar"):
                self.assertEqual(ts[name].shape, (n,), name)
            for name in ("stress_kinetic", "stress_potential", "stress_dissipative"):
                self.assertEqual(ts[name].shape, (n, 3, 3), name)
            strain = ts["strain"]
            self.assertTrue(np.all(np.diff(strain) > 0), "strain must increase strictly")
            self.assertTrue(np.all(np.diff(ts["step"]) > 0))
            self.assertEqual(strain[0], 0.0)
            p = run.parameters
            one_step = p["shear_rate"] * p["dt"]
            self.assertLessEqual(abs(strain[-1] - (PRE_STRAIN + TOTAL_STRAIN)), one_step * (1 + 1e-9))
            self.assertEqual(int(ts["step"][-1]), p["n_steps"])
            # The samples averaged are those of the window.
            lo, _ = run.averaging_window()
            self.assertEqual(int(np.sum(strain >= lo * (1 - 1e-12))), run.results["n_samples_averaged"])
            only = run.timeseries(["strain", "no_such_dataset"])
            self.assertEqual(list(only), ["strain"])
            # Units: strings where the file has them, never required.
            for name, unit in run.units("timeseries").items():
                self.assertIn(name, ts)
                self.assertIsInstance(unit, str)

    def test_stress_series(self):
        with sphshear_io.RunFile(self.run_path) as run:
            ts = run.timeseries()
            raw = run.stress_series()
            self.assertTrue(np.array_equal(raw["S_kin"], -ts["stress_kinetic"][:, 0, 2]))
            self.assertTrue(np.array_equal(raw["S_diss"], -ts["stress_dissipative"][:, 0, 2]))
            tot = ts["stress_kinetic"] + ts["stress_potential"] + ts["stress_dissipative"]
            self.assertTrue(np.array_equal(raw["P_tot"], np.trace(tot, axis1=1, axis2=2) / 3.0))
            s = run.stress_series(normalised=True)
            d = run.dimensionless
            self.assertTrue(np.array_equal(s["S_pot"], -ts["stress_potential"][:, 0, 2] / d["Sigma_shear"]))
            self.assertTrue(np.array_equal(s["rho"], ts["density_mean"] / run.parameters["rho0"]))
            # The mean over the window is the /results value (another summation order: not bitwise).
            sel = s["strain"] >= run.averaging_window()[0] * (1 - 1e-12)
            for q in ("S_kin", "S_pot", "S_diss", "S_tot"):
                self.assertAlmostEqual(float(np.mean(raw[q][sel])) / run.results[q], 1.0, places=9, msg=q)

    def test_snapshots_and_structure(self):
        with sphshear_io.RunFile(self.run_path) as run:
            steps = run.snapshot_steps()
            self.assertEqual(steps[0], 0)
            self.assertEqual(steps[-1], run.parameters["n_steps"])
            last = run.snapshot()
            n = N_PER_SIDE ** 3
            for name in ("position", "velocity", "acceleration"):
                self.assertEqual(last[name].shape, (n, 3), name)
            for name in ("density", "pressure"):
                self.assertEqual(last[name].shape, (n,), name)
            self.assertEqual(last["stress_kinetic"].shape, (3, 3))
            self.assertEqual(last["step"], steps[-1])
            self.assertTrue(np.all(np.abs(last["position"]) <= run.parameters["L"] / 2))
            first = run.snapshot(0)
            self.assertEqual(first["step"], 0)
            with self.assertRaises(KeyError):
                run.snapshot(steps[-1] + 1)
            st = run.structure()
            self.assertIsNotNone(st)
            self.assertEqual(st["g_r"].shape, (len(st["strain"]), st["bins"]))

    def test_refuses_other_files(self):
        with self.assertRaises(sphshear_io.SchemaError) as e:
            sphshear_io.RunFile(self.other_path)
        self.assertIn("something-else/1", str(e.exception))
        text = os.path.join(self.dir, "text.h5")
        with open(text, "w") as f:
            f.write("not HDF5\n")
        with self.assertRaises(sphshear_io.SchemaError):
            sphshear_io.RunFile(text)
        with self.assertRaises(sphshear_io.SchemaError):
            sphshear_io.AnalysisFile(self.run_path)
        with self.assertRaises(FileNotFoundError):
            sphshear_io.RunFile(os.path.join(self.dir, "absent.h5"))
        self.assertEqual(sphshear_io.schema_of(self.run_path), "sphshear-run/1")

    def test_running_file(self):
        with sphshear_io.RunFile(self.running_path) as run:
            self.assertEqual(run.status, "running")
            self.assertIsNone(run.results)
            self.assertEqual(run.results_datasets(), {})
            self.assertEqual(run.averaging_window(), (PRE_STRAIN + TOTAL_STRAIN / 2, PRE_STRAIN + TOTAL_STRAIN))
            u = run.units("timeseries")
            self.assertEqual(u["stress_kinetic"], "Pa")
            self.assertEqual(u["density_mean"], "kg/m^3")
            self.assertEqual(run.units("no_such_group"), {})

    def test_sweep_and_analysis_files(self):
        with sphshear_io.SweepFile(os.path.join(CORPUS, "sweep.h5")) as sweep:
            self.assertEqual(sweep.attrs["schema"], "sphshear-sweep/1")
            classes = sweep.classes()
            self.assertEqual(sweep.n_classes, len(classes["Re"]))
            self.assertNotIn("seeds", classes)
            seeds = sweep.class_seeds()
            self.assertEqual(seeds["seed"].shape[0], sweep.n_classes)
            self.assertEqual(len(sweep.members()["index"]), len(sweep.members()["class_id"]))
        with sphshear_io.AnalysisFile(os.path.join(CORPUS, "analysis.h5")) as a:
            pts = a.points()
            n = len(pts["Re"])
            self.assertTrue(all(v.shape == (n,) for v in pts.values()))
            self.assertIsNotNone(a.seed_points())
            fits = a.fits()
            self.assertIn("k", fits["eq16"])
            self.assertIsInstance(fits["threshold"]["status"], str)
            self.assertIn("note_eq19", a.fits_attrs)
        with sphshear_io.open_file(os.path.join(CORPUS, "analysis.h5")) as f:
            self.assertIsInstance(f, sphshear_io.AnalysisFile)

    # ---- plot_run.py --------------------------------------------------------------------------------------

    def test_plot_run_formats(self):
        prefix = os.path.join(self.dir, "out", "plot")
        os.makedirs(os.path.dirname(prefix), exist_ok=True)
        r = script("plot_run.py", self.run_path, "-o", prefix, "--formats", "pdf,png,svg")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertTrue(nonempty(prefix + ".pdf", b"%PDF"))
        self.assertTrue(nonempty(prefix + ".png", b"\x89PNG"))
        self.assertTrue(nonempty(prefix + ".svg", b"<svg"))
        self.assertIn("averaging window: strain 1.5..2.5", r.stdout)

    def test_plot_run_default_names(self):
        d = os.path.join(self.dir, "default")
        os.makedirs(d, exist_ok=True)
        path = os.path.join(d, "case.h5")
        shutil.copy(self.run_path, path)
        r = script("plot_run.py", path)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(sorted(os.listdir(d)), ["case.h5", "case.pdf", "case.png"])

    def test_plot_run_refuses_a_file_that_is_not_a_run_file(self):
        prefix = os.path.join(self.dir, "refused")
        for path in (self.other_path, os.path.join(CORPUS, "analysis.h5")):
            r = script("plot_run.py", path, "-o", prefix)
            self.assertNotEqual(r.returncode, 0)
            lines = r.stderr.strip().splitlines()
            self.assertEqual(len(lines), 1, r.stderr)
            self.assertIn("not a sphshear run file", lines[0])
            self.assertFalse(any(os.path.exists(prefix + "." + e) for e in ("pdf", "png")))

    def test_plot_run_running_file(self):
        prefix = os.path.join(self.dir, "running-plot")
        r = script("plot_run.py", self.running_path, "-o", prefix)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("no /results", r.stdout)
        self.assertTrue(nonempty(prefix + ".pdf", b"%PDF"))
        self.assertTrue(nonempty(prefix + ".png", b"\x89PNG"))

    # ---- the study figures ----------------------------------------------------------------------------------

    def test_plot_structure_formats(self):
        stem = os.path.join(self.dir, "structure")
        r = script("plot_structure.py", self.run_path, "--out", stem + ".png")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(r.stdout.split(), [stem + ".png", stem + ".pdf", stem + ".svg"])
        self.assertTrue(nonempty(stem + ".svg", b"<svg"))

    def test_plot_figures_formats(self):
        out = os.path.join(self.dir, "figures")
        r = script("plot_figures.py", os.path.join(CORPUS, "analysis.h5"), "--out", out)
        self.assertEqual(r.returncode, 0, r.stderr)
        for i in (1, 2, 3, 4):
            self.assertTrue(nonempty(os.path.join(out, f"fig{i}.png"), b"\x89PNG"))
            self.assertTrue(nonempty(os.path.join(out, f"fig{i}.pdf"), b"%PDF"))
            self.assertTrue(nonempty(os.path.join(out, f"fig{i}.svg"), b"<svg"))


def main():
    global EXE
    argv = sys.argv[1:]
    if argv and not argv[0].startswith("-"):
        EXE = argv.pop(0)
    EXE = EXE or os.environ.get("SPHSHEAR_EXE") or os.path.join(ROOT, "build", "openmp", "sphshear")
    if not (os.path.isfile(EXE) and os.access(EXE, os.X_OK)):
        print(f"test_scripts: no sphshear binary at {EXE} (give it as the first argument or SPHSHEAR_EXE)",
              file=sys.stderr)
        return 2
    EXE = os.path.abspath(EXE)
    prog = unittest.main(argv=[sys.argv[0]] + argv, exit=False, verbosity=2)
    return 0 if prog.result.wasSuccessful() else 1


if __name__ == "__main__":
    sys.exit(main())
