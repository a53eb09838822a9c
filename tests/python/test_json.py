"""`--json` of run, ensemble, predict, analyze and info: one JSON document on stdout, checked against the files.

Run: SPHSHEAR_EXE=build/openmp/sphshear /usr/bin/python3 tests/python/test_json.py
"""
import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

import h5py

EXE = os.environ.get("SPHSHEAR_EXE", "build/openmp/sphshear")
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CORPUS = os.path.join(ROOT, "tests", "fuzz-corpus", "hdf5")
SMALL = ["--kokkos-threads=1", "--progress", "none", "--set", "particles.n_per_side=6",
         "--set", "shear.total_strain=4"]


def sphshear(*args, check=True, cwd=None):
    p = subprocess.run([EXE, *args], capture_output=True, text=True, cwd=cwd)
    if check and p.returncode != 0:
        raise AssertionError(f"sphshear {' '.join(args)}: status {p.returncode}: {p.stderr}")
    return p


class JsonOutput(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="sphshear-json-")

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.dir)

    def test_run_gives_the_files_results_exactly(self):
        path = os.path.join(self.dir, "run.h5")
        out = json.loads(sphshear("run", *SMALL, "--set", f"output.file={path}", "--json").stdout)
        self.assertEqual(out["schema"], "sphshear-run-summary/1")
        with h5py.File(path, "r") as f:
            r, dl = f["results"].attrs, f["dimensionless"].attrs
            for name in ("S_kin", "S_pot", "S_diss", "S_tot", "P_tot", "density_mean", "I"):
                q = out["results"][name]
                self.assertEqual(q["value"], r[name], name)  # the shortest text that reads back exactly
                self.assertEqual(q["stderr"], r[name + "_stderr"], name)
            self.assertEqual(out["results"]["S_diss"]["unit"], "Pa")
            self.assertEqual(out["results"]["S_diss"]["normalised"], r["S_diss"] / dl["Sigma_shear"])
            self.assertEqual(out["results"]["P_tot"]["normalised_by"], "Sigma_stiff")
            self.assertEqual(out["dimensionless"]["Re"], dl["Re"])
            self.assertEqual(out["n_particles"], 216)
            self.assertEqual(out["steps"], int(f["parameters"].attrs["n_steps"]))
            self.assertEqual(out["stationarity"]["max_abs_drift"], r["max_abs_drift"])
            self.assertEqual(out["structure"]["arrangement"], r["arrangement"])
        self.assertEqual(out["run_file"], path)
        self.assertEqual(out["xdmf_file"], os.path.join(self.dir, "run.xdmf"))

    def test_ensemble_lists_every_member_and_its_failure(self):
        good = os.path.join(self.dir, "m1.toml")
        printed = sphshear("run", *SMALL, "--set", f"output.file={self.dir}/m1.h5", "--print-config").stdout
        with open(good, "w") as f:
            f.write(printed)
        bad = os.path.join(self.dir, "m2.toml")
        with open(bad, "w") as f:  # its output directory does not exist: refused before it starts
            f.write(printed.replace(f"{self.dir}/m1.h5", f"{self.dir}/missing/m2.h5"))
        p = sphshear("ensemble", good, bad, "--json", "--progress", "none", "--kokkos-threads=1", check=False)
        self.assertEqual(p.returncode, 1, p.stderr)
        out = json.loads(p.stdout)
        self.assertEqual(out["schema"], "sphshear-ensemble-summary/1")
        self.assertEqual(out["failed"], 1)
        self.assertEqual([m["ok"] for m in out["members"]], [True, False])
        self.assertEqual(out["members"][0]["summary"]["n_particles"], 216)
        self.assertEqual(out["members"][1]["exit_code"], 5)
        self.assertIn("m2.h5", out["members"][1]["error"])

    def test_predict_gives_the_dimensionless_numbers_and_refuses_with_nothing_on_stdout(self):
        out = json.loads(sphshear("predict", "--s", "1e-4", "--shear-rate", "1000", "--eta0", "0.1", "--B", "400",
                                  "--json").stdout)
        self.assertEqual(out["schema"], "sphshear-prediction/1")
        self.assertEqual(out["dimensionless"]["Re"], 1000.0 * 1000.0 * 1e-4 * 1e-4 / 0.1)
        self.assertEqual(out["input"]["B"], {"value": 400, "unit": "Pa"})
        p = out["predicted"]["P_tot_over_Sigma_stiff"]
        self.assertGreater(p["value"], 0)
        self.assertGreater(p["stderr"], 0)
        self.assertEqual(out["predicted"]["P_tot"]["value"], p["value"] * 7 * 400)
        self.assertIsInstance(out["warnings"], list)
        bad = sphshear("predict", "--s", "1e-3", "--shear-rate", "1000", "--eta0", "0.1", "--B", "0.3", "--json",
                       check=False)
        self.assertEqual(bad.returncode, 2)
        self.assertEqual(bad.stdout, "")
        self.assertEqual(bad.stderr.count("\n"), 1 + bad.stderr.count("OMP_PROC_BIND") * 4, bad.stderr)

    def test_analyze_gives_the_fits_of_its_analysis_file(self):
        prefix = os.path.join(self.dir, "analysis")
        out = json.loads(sphshear("analyze", os.path.join(CORPUS, "sweep.h5"), "--out", prefix, "--json").stdout)
        self.assertEqual(out["schema"], "sphshear-analysis-summary/1")
        self.assertEqual(out["outputs"][0], prefix + ".h5")
        with h5py.File(prefix + ".h5", "r") as f:
            self.assertEqual(out["classes"], len(f["points"]["class_id"]))
            for law, params in (("eq16", ["k"]), ("eq19", ["beta_inert", "beta_int", "m_int"])):
                if law not in out["laws"]:
                    continue
                for name in params:
                    self.assertEqual(out["laws"][law][name]["value"], f["fits"][law].attrs[name], (law, name))
            self.assertIn("eq16", out["laws"])
            # Provenance and units of the analysis file.
            self.assertEqual(f.attrs["command_line"].split()[1], "analyze")
            self.assertEqual(f["points"]["Re"].attrs["units"], "1")

    def test_info_names_the_build(self):
        out = json.loads(sphshear("info", "--json").stdout)
        self.assertEqual(out["schema"], "sphshear-info/1")
        self.assertIn(out["build_backend"], out["enabled_backends"])
        self.assertRegex(out["git_commit"], r"^([0-9a-f]{40}(-dirty)?|unknown)$")


if __name__ == "__main__":
    unittest.main()
