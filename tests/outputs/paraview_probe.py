"""Open a results file with ParaView's own readers and print what they read, as JSON (run by
tests/outputs/test_paraview_readers.py in a separate process: ParaView's VTK stays out of pytest's).

    python paraview_probe.py {xdmf|xdmf3|vtk-xdmf3|vtu|pvd|csv} FILE [{xdmf|...} FILE]...

`vtk-xdmf3` is VTK's own vtkXdmf3Reader called from plain Python, without paraview.simple: the call the
README documents for reading fields.xdmf from a script (meshio cannot read it).

Prints a JSON list, per file {"times": [...], "steps": [[block, ...] per time]}; a block is {"class", "points", "cells",
"origin", "spacing", "dims" (image data), "cell"/"point"/"field": {array name: values}}; a table (csv) is
{"class", "rows": {column name: values}}.
"""
import json
import sys

from paraview import servermanager
from paraview.simple import CSVReader, PVDReader, XDMFReader, Xdmf3ReaderT, XMLUnstructuredGridReader
from vtkmodules.util.numpy_support import vtk_to_numpy


def leaves(data):
    if data.IsA("vtkMultiBlockDataSet"):
        return [b for i in range(data.GetNumberOfBlocks()) for b in leaves(data.GetBlock(i))]
    return [data]


def arrays(attributes):
    return {attributes.GetArrayName(i): vtk_to_numpy(attributes.GetAbstractArray(i)).tolist()
            for i in range(attributes.GetNumberOfArrays())}


def describe(block):
    if block.IsA("vtkTable"):
        return {"class": block.GetClassName(), "rows": arrays(block.GetRowData())}
    out = {"class": block.GetClassName(), "points": block.GetNumberOfPoints(), "cells": block.GetNumberOfCells(),
           "cell": arrays(block.GetCellData()), "point": arrays(block.GetPointData()),
           "field": arrays(block.GetFieldData())}
    if block.IsA("vtkImageData"):
        out.update(origin=list(block.GetOrigin()), spacing=list(block.GetSpacing()), dims=list(block.GetDimensions()))
    if block.IsA("vtkPointSet"):
        out["coordinates"] = vtk_to_numpy(block.GetPoints().GetData()).tolist()
    return out


def read_with_vtk(path):
    """fields.xdmf through vtkXdmf3Reader, as README "Reading a run while it runs" shows."""
    from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline
    from vtkmodules.vtkIOXdmf3 import vtkXdmf3Reader

    reader = vtkXdmf3Reader()
    reader.SetFileName(str(path))
    reader.UpdateInformation()
    times = list(reader.GetOutputInformation(0).Get(vtkStreamingDemandDrivenPipeline.TIME_STEPS()) or [])
    steps = []
    for t in times:
        reader.UpdateTimeStep(t)
        steps.append([describe(b) for b in leaves(reader.GetOutputDataObject(0))])
    return {"times": times, "steps": steps}


def read(kind, path):
    if kind == "vtk-xdmf3":
        return read_with_vtk(path)
    if kind == "xdmf":
        reader = XDMFReader(FileNames=[path])
    elif kind == "xdmf3":
        reader = Xdmf3ReaderT(FileName=[path])
    elif kind == "csv":
        reader = CSVReader(FileName=[path])
    elif kind == "vtu":
        reader = XMLUnstructuredGridReader(FileName=[path])
    else:
        reader = PVDReader(FileName=path)
    reader.UpdatePipelineInformation()
    times = list(reader.TimestepValues) if reader.TimestepValues else []
    steps = []
    for t in times or [None]:
        reader.UpdatePipeline() if t is None else reader.UpdatePipeline(t)
        steps.append([describe(b) for b in leaves(servermanager.Fetch(reader))])
    return {"times": times, "steps": steps}


if __name__ == "__main__":
    args = sys.argv[1:]
    print(json.dumps([read(kind, path) for kind, path in zip(args[::2], args[1::2])]))
