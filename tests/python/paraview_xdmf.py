"""Opens a run's XDMF sidecar with ParaView's own reader and renders its last snapshot.

Run under ParaView's Python (Debian: python3-paraview):
    pvpython --force-offscreen-rendering tests/python/paraview_xdmf.py [RUN.h5] [--png OUT.png]
Without RUN.h5 it makes a small run with $SPHSHEAR_EXE (N = 216, strain 4, a snapshot every 100 steps). It
checks every time step against the HDF5 file (point count, positions, the arrays, the field data) and writes a
PNG of the last snapshot, its particles coloured by the magnitude of the peculiar velocity
c = v - shear_rate x e_z. Exit status 0 when every check holds.
"""
import argparse
import os
import subprocess
import sys
import tempfile

import h5py
import numpy as np
from paraview import servermanager
from paraview import simple as pv
from vtk.util.numpy_support import vtk_to_numpy


def fail(message):
    print(f"paraview_xdmf: FAILED: {message}", file=sys.stderr)
    sys.exit(1)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run", nargs="?")
    ap.add_argument("--png", default=None)
    args = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="sphshear-paraview-")
    run = args.run
    if run is None:
        exe = os.environ.get("SPHSHEAR_EXE", "build/openmp/sphshear")
        run = os.path.join(tmp, "run.h5")
        subprocess.run([exe, "run", "--progress", "none", "--kokkos-threads=1",
                        "--set", "particles.n_per_side=6", "--set", "shear.total_strain=4",
                        "--set", "output.snapshot_every=100", "--set", f"output.file={run}"],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    xdmf = os.path.splitext(run)[0] + ".xdmf"
    png = args.png or os.path.join(tmp, "last-snapshot.png")

    reader = pv.OpenDataFile(xdmf)
    if reader is None:
        fail(f"ParaView found no reader for {xdmf}")
    with h5py.File(run, "r") as f:
        n = int(f["parameters"].attrs["n_particles"])
        rate = float(f["parameters"].attrs["shear_rate"])
        names = sorted(f["snapshots"])
        times = [float(f["snapshots"][s].attrs["time"]) for s in names]
        if list(reader.TimestepValues) != times:
            fail(f"time steps {list(reader.TimestepValues)} are not the snapshots' times {times}")
        for name, t in zip(names, times):
            g = f["snapshots"][name]
            reader.UpdatePipeline(t)
            data = servermanager.Fetch(reader)
            if data.GetNumberOfPoints() != n:
                fail(f"{name}: {data.GetNumberOfPoints()} points, the file has {n} particles")
            np.testing.assert_array_equal(vtk_to_numpy(data.GetPoints().GetData()), g["position"][:])
            pd = data.GetPointData()
            arrays = sorted(pd.GetArrayName(i) for i in range(pd.GetNumberOfArrays()))
            if arrays != ["acceleration", "density", "pressure", "velocity"]:
                fail(f"{name}: point arrays {arrays}")
            for key in arrays:
                np.testing.assert_array_equal(vtk_to_numpy(pd.GetArray(key)), g[key][:])
            fd = data.GetFieldData()
            field = {fd.GetArrayName(i): vtk_to_numpy(fd.GetArray(i)) for i in range(fd.GetNumberOfArrays())}
            expected = {"step": g.attrs["step"], "strain": g.attrs["strain"],
                        "lees_edwards_offset": g.attrs["lees_edwards_offset"],
                        "L": f["parameters"].attrs["L"], "shear_rate": rate}
            for key, value in expected.items():
                if key not in field or field[key].ravel()[0] != value:
                    fail(f"{name}: field data {key} = {field.get(key)}, the file has {value}")
            for key in ("stress_kinetic", "stress_potential", "stress_dissipative"):
                np.testing.assert_array_equal(field[key].ravel(), g[key][:].ravel())
        last = names[-1]

    # The last snapshot, coloured by |c|: the peculiar velocity that the kinetic stress is made of.
    reader.UpdatePipeline(times[-1])
    calc = pv.Calculator(Input=reader)
    calc.ResultArrayName = "peculiar_velocity"
    calc.Function = f"velocity - {rate!r}*coordsX*kHat"
    view = pv.CreateRenderView()
    view.ViewSize = [900, 700]
    view.OrientationAxesVisibility = 1
    view.ViewTime = times[-1]
    display = pv.Show(calc, view)
    display.SetRepresentationType("Points")
    display.PointSize = 6
    display.RenderPointsAsSpheres = 1
    pv.ColorBy(display, ("POINTS", "peculiar_velocity", "Magnitude"))
    # The periodic cell [-L/2, L/2)^3.
    with h5py.File(run, "r") as f:
        half = 0.5 * float(f["parameters"].attrs["L"])
    box = pv.Box(XLength=2 * half, YLength=2 * half, ZLength=2 * half)
    outline = pv.Show(box, view)
    outline.SetRepresentationType("Outline")
    outline.AmbientColor = outline.DiffuseColor = [1.0, 1.0, 1.0]
    display.RescaleTransferFunctionToDataRange(True, False)
    display.SetScalarBarVisibility(view, True)
    bar = pv.GetScalarBar(pv.GetColorTransferFunction("peculiar_velocity"), view)
    bar.Title = "peculiar speed (m/s)"
    bar.ComponentTitle = ""
    view.CameraPosition = [1.0, 0.6, 0.8]
    view.CameraFocalPoint = [0.0, 0.0, 0.0]
    view.CameraViewUp = [0.0, 1.0, 0.0]
    view.ResetCamera()
    pv.Render(view)
    pv.SaveScreenshot(png, view, ImageResolution=[900, 700])
    from vtkmodules.vtkIOImage import vtkPNGReader
    r = vtkPNGReader()
    r.SetFileName(png)
    r.Update()
    pixels = vtk_to_numpy(r.GetOutput().GetPointData().GetScalars())
    colours = len(np.unique(pixels.reshape(len(pixels), -1), axis=0))
    if colours < 50:
        fail(f"{png} has {colours} colours: nothing was drawn")
    print(f"paraview_xdmf: {len(names)} time steps of {n} particles read by {reader.GetXMLName()}; "
          f"{png}: snapshot {last}, {colours} colours")


if __name__ == "__main__":
    main()
