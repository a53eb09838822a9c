"""The XDMF sidecar of a run file, read back with meshio and checked against the HDF5 file.

Run: SPHSHEAR_EXE=build/openmp/sphshear /usr/bin/python3 tests/python/test_xdmf.py
Makes a small run (N = 216, strain 4, a snapshot every 100 steps) in a temporary directory.
"""
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

import h5py
import numpy as np

try:
    import meshio
except ImportError:  # python3-meshio
    meshio = None

EXE = os.environ.get("SPHSHEAR_EXE", "build/openmp/sphshear")


def small_run(directory, name="run.h5", extra=()):
    path = os.path.join(directory, name)
    cmd = [EXE, "run", "--progress", "none", "--kokkos-threads=1",
           "--set", "particles.n_per_side=6", "--set", "shear.total_strain=4",
           "--set", "output.snapshot_every=100", "--set", f"output.file={path}", *extra]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    return path


class XdmfWithMeshio(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="sphshear-xdmf-")
        cls.run_file = small_run(cls.dir)
        cls.xdmf = os.path.join(cls.dir, "run.xdmf")

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.dir)

    def read_series(self, xdmf):
        out = []
        with meshio.xdmf.TimeSeriesReader(xdmf) as reader:
            points, cells = reader.read_points_cells()
            for k in range(reader.num_steps):
                out.append(reader.read_data(k))
        return points, cells, out

    def test_every_snapshot_is_a_time_step_with_the_files_arrays(self):
        points, cells, steps = self.read_series(self.xdmf)
        with h5py.File(self.run_file, "r") as f:
            n = int(f["parameters"].attrs["n_particles"])
            self.assertEqual(n, 216)
            names = sorted(f["snapshots"])
            self.assertEqual(len(steps), len(names))
            self.assertGreater(len(names), 2)
            first = f["snapshots"][names[0]]
            np.testing.assert_array_equal(points, first["position"][:])
            self.assertEqual(len(cells), 1)
            self.assertEqual(cells[0].type, "vertex")
            np.testing.assert_array_equal(cells[0].data.ravel(), np.arange(n))
            for (t, point_data, _), name in zip(steps, names):
                g = f["snapshots"][name]
                self.assertEqual(t, g.attrs["time"])  # written as the shortest text that reads back exactly
                self.assertEqual(sorted(point_data), ["acceleration", "density", "pressure", "velocity"])
                for key in point_data:
                    np.testing.assert_array_equal(point_data[key], g[key][:])

    def test_the_command_rewrites_the_same_sidecar_and_refuses_a_foreign_file(self):
        with open(self.xdmf) as f:
            written_by_the_run = f.read()
        os.remove(self.xdmf)
        subprocess.run([EXE, "xdmf", self.run_file], check=True, stdout=subprocess.DEVNULL)
        with open(self.xdmf) as f:
            self.assertEqual(f.read(), written_by_the_run)
        # Elsewhere: the path to the run file is relative to the sidecar.
        sub = os.path.join(self.dir, "views")
        os.makedirs(sub, exist_ok=True)
        other = os.path.join(sub, "r.xdmf")
        subprocess.run([EXE, "xdmf", self.run_file, "--out", other], check=True, stdout=subprocess.DEVNULL)
        with open(other) as f:
            self.assertIn(">../run.h5:/snapshots/", f.read())
        _, _, steps = self.read_series(other)
        self.assertEqual(len(steps), len(self.read_series(self.xdmf)[2]))
        # A file that sphshear did not write is never replaced.
        foreign = os.path.join(self.dir, "mine.xdmf")
        with open(foreign, "w") as f:
            f.write("<?xml version='1.0'?>\n<Xdmf/>\n")
        p = subprocess.run([EXE, "xdmf", self.run_file, "--out", foreign], capture_output=True, text=True)
        self.assertEqual(p.returncode, 5, p.stderr)
        self.assertIn("not an XDMF sidecar written by sphshear", p.stderr)
        with open(foreign) as f:
            self.assertEqual(f.read(), "<?xml version='1.0'?>\n<Xdmf/>\n")

    def test_a_run_beside_a_foreign_sidecar_is_refused_before_it_starts(self):
        d = tempfile.mkdtemp(prefix="sphshear-xdmf-foreign-", dir=self.dir)
        with open(os.path.join(d, "run.xdmf"), "w") as f:
            f.write("user's own file\n")
        p = subprocess.run([EXE, "run", "--progress", "none", "--set", f"output.file={d}/run.h5"],
                           capture_output=True, text=True)
        self.assertEqual(p.returncode, 5, p.stderr)
        self.assertFalse(os.path.exists(os.path.join(d, "run.h5")))
        with open(os.path.join(d, "run.xdmf")) as f:
            self.assertEqual(f.read(), "user's own file\n")

    def test_a_file_without_particle_index_gets_the_connectivity_inline(self):
        old = os.path.join(self.dir, "old.h5")
        shutil.copy(self.run_file, old)
        with h5py.File(old, "r+") as f:
            del f["particle_index"]
        subprocess.run([EXE, "xdmf", old], check=True, stdout=subprocess.DEVNULL)
        with open(os.path.join(self.dir, "old.xdmf")) as f:
            self.assertNotIn("particle_index", f.read())
        points, cells, steps = self.read_series(os.path.join(self.dir, "old.xdmf"))
        np.testing.assert_array_equal(cells[0].data.ravel(), np.arange(216))
        self.assertEqual(len(steps), len(self.read_series(self.xdmf)[2]))

    def test_rows_a_kill_left_unwritten_are_not_read(self):
        sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
                                        "scripts"))
        import sphshear_io
        torn = os.path.join(self.dir, "torn.h5")
        shutil.copy(self.run_file, torn)
        with h5py.File(torn, "r+") as f:
            n = len(f["timeseries"]["step"])
            for d in f["timeseries"].values():
                d.resize(n + 3, axis=0)  # rows that read as the fill value, as a kill can leave them
            f.attrs["status"] = "running"
        ts = sphshear_io.RunFile(torn).timeseries()
        self.assertEqual(len(ts["step"]), n)
        self.assertEqual(len(ts["stress_kinetic"]), n)
        p = subprocess.run([EXE, "validate", torn], capture_output=True, text=True)
        self.assertEqual(p.returncode, 0, p.stderr)


if __name__ == "__main__":
    if meshio is None:
        print("test_xdmf: skipped: python3-meshio is not installed", file=sys.stderr)
        sys.exit(77)  # CTest's SKIP_RETURN_CODE
    unittest.main()
