#!/usr/bin/python3
"""Writes the volume-format test fixtures into OUT_DIR and, in OUT_DIR/expected.json, what the
files' own tools say they hold: nibabel for NIfTI, pydicom for DICOM, pyopenvdb for OpenVDB,
numpy for the NRRD files written here. The C++ tests compare the loaders against this file,
so no expected value comes from Penumbra's own loaders.

Usage: /usr/bin/python3 make_format_fixtures.py OUT_DIR   (Debian's python3-nibabel,
python3-pydicom, python3-numpy, python3-openvdb)
"""
import copy
import gzip
import json
import os
import random
import sys
import zipfile

import numpy as np
import nibabel
import pydicom
import pyopenvdb as vdb

NIBABEL_DATA = "/usr/lib/python3/dist-packages/nibabel/tests/data"
PYDICOM_DATA = "/usr/lib/python3/dist-packages/pydicom/data/test_files"


def samples(values, count=12, seed=1):
    """A few (x, y, z, value) of a volume indexed values[x, y, z], corners included."""
    rng = random.Random(seed)
    nx, ny, nz = values.shape
    points = [(0, 0, 0), (nx - 1, ny - 1, nz - 1)]
    points += [(rng.randrange(nx), rng.randrange(ny), rng.randrange(nz)) for _ in range(count)]
    return [[x, y, z, float(values[x, y, z])] for x, y, z in points]


def describe(values, spacing):
    return {"dims": list(values.shape), "spacing": [float(s) for s in spacing],
            "range": [float(values.min()), float(values.max())], "samples": samples(values)}


def nifti_expectations():
    out = {}
    for name, index in [("anatomical.nii", 0), ("example4d.nii.gz", 0), ("example4d.nii.gz", 1),
                        ("functional.nii", 0), ("example_nifti2.nii.gz", 0),
                        ("example_nifti2.nii.gz", 1)]:
        image = nibabel.load(os.path.join(NIBABEL_DATA, name))
        data = np.asanyarray(image.dataobj, dtype=np.float64)  # scl_slope/inter applied
        if data.ndim == 4:
            data = data[..., index]
        entry = describe(data, image.header.get_zooms()[:3])
        entry.update({"path": os.path.join(NIBABEL_DATA, name), "volume": index,
                      "format": "nifti-2" if isinstance(image.header, nibabel.Nifti2Header)
                      else "nifti-1"})
        out[f"{name}#{index}"] = entry
    return out


def dicom_values(ds):
    """pixel_array rescaled, indexed [x, y, z] (x along a row)."""
    pixels = ds.pixel_array.astype(np.float64)
    if pixels.ndim == 2:
        pixels = pixels[np.newaxis]
    pixels = pixels * float(ds.get("RescaleSlope", 1.0)) + float(ds.get("RescaleIntercept", 0.0))
    return np.transpose(pixels, (2, 1, 0))  # (frame, row, column) -> (column, row, frame)


def dicom_expectations():
    out = {}
    for name in ["CT_small.dcm", "MR_small.dcm", "MR_small_bigendian.dcm", "MR_small_RLE.dcm",
                 "MR_small_implicit.dcm", "JPEG2000.dcm"]:
        path = os.path.join(PYDICOM_DATA, name)
        ds = pydicom.dcmread(path)
        row_spacing, column_spacing = (float(v) for v in ds.PixelSpacing)
        thickness = float(ds.get("SliceThickness") or 1.0)
        entry = describe(dicom_values(ds), [column_spacing, row_spacing, thickness])
        entry.update({"path": path, "format": "dicom"})
        out[name] = entry
    return out


def write_series(folder, base, count, step, shuffle_seed, tweak=None):
    """`count` slices made from one real file: positions `step` mm apart along the slice
    normal, pixels shifted per slice, intercept varied per slice, file names shuffled."""
    os.makedirs(folder, exist_ok=True)
    orientation = [float(v) for v in base.ImageOrientationPatient]
    normal = np.cross(orientation[:3], orientation[3:])
    origin = np.array([float(v) for v in base.ImagePositionPatient])
    order = list(range(count))
    random.Random(shuffle_seed).shuffle(order)
    paths = []
    for i in range(count):
        ds = copy.deepcopy(base)
        pixels = np.roll(base.pixel_array, 7 * i, axis=1).astype(base.pixel_array.dtype) + i * 13
        ds.PixelData = pixels.astype(base.pixel_array.dtype).tobytes()
        ds.ImagePositionPatient = [f"{v:.6f}" for v in origin + normal * step * i]
        ds.InstanceNumber = i + 1
        ds.RescaleIntercept = float(ds.get("RescaleIntercept", 0.0)) + i
        ds.SOPInstanceUID = f"{base.SOPInstanceUID}.{i + 1}"
        if tweak:
            tweak(i, ds)
        path = os.path.join(folder, f"slice_{order[i]:03d}.dcm")
        ds.save_as(path)
        paths.append(path)
    return paths


def series_expectation(paths):
    slices = [pydicom.dcmread(p) for p in paths]
    orientation = [float(v) for v in slices[0].ImageOrientationPatient]
    normal = np.cross(orientation[:3], orientation[3:])
    slices.sort(key=lambda ds: float(np.dot([float(v) for v in ds.ImagePositionPatient], normal)))
    positions = [np.dot([float(v) for v in ds.ImagePositionPatient], normal) for ds in slices]
    values = np.concatenate([dicom_values(ds) for ds in slices], axis=2)
    row_spacing, column_spacing = (float(v) for v in slices[0].PixelSpacing)
    z_spacing = (positions[-1] - positions[0]) / (len(slices) - 1)
    return describe(values, [column_spacing, row_spacing, z_spacing])


def dicom_series(out_dir):
    base = pydicom.dcmread(os.path.join(PYDICOM_DATA, "CT_small.dcm"))
    folder = os.path.join(out_dir, "ct_series")
    paths = write_series(folder, base, 6, 2.5, shuffle_seed=3)
    entry = series_expectation(paths)
    entry.update({"path": folder, "format": "dicom"})
    with open(os.path.join(folder, "README.txt"), "w") as f:  # not DICOM: skipped
        f.write("six CT slices made from pydicom's CT_small.dcm\n")
    zip_path = os.path.join(out_dir, "ct_series.zip")
    with zipfile.ZipFile(zip_path, "w", zipfile.ZIP_DEFLATED) as z:
        for p in sorted(os.listdir(folder)):
            z.write(os.path.join(folder, p), f"series/{p}")
    zipped = dict(entry, path=zip_path)

    # Broken series, each refused with its own error.
    write_series(os.path.join(out_dir, "bad_duplicate"), base, 4, 2.5, 4,
                 lambda i, ds: setattr(ds, "ImagePositionPatient",
                                       list(base.ImagePositionPatient)) if i == 2 else None)
    write_series(os.path.join(out_dir, "bad_uneven"), base, 4, 2.5, 5,
                 lambda i, ds: ds.ImagePositionPatient.__setitem__(
                     2, float(ds.ImagePositionPatient[2]) + (1.0 if i == 3 else 0.0)))
    write_series(os.path.join(out_dir, "bad_two_series"), base, 4, 2.5, 6,
                 lambda i, ds: setattr(ds, "SeriesInstanceUID",
                                       base.SeriesInstanceUID + ".2") if i == 1 else None)
    return {"ct_series": entry, "ct_series.zip": zipped}


def nrrd_files(out_dir):
    rng = np.random.default_rng(7)
    out = {}
    # Attached, gzip, int16 big-endian, anisotropic space directions (lengths 0.5, 0.75, 2).
    values = rng.integers(-3000, 3000, size=(9, 7, 5)).astype(np.int16)
    data = gzip.compress(values.transpose(2, 1, 0).astype(">i2").tobytes())  # x fastest
    header = ("NRRD0004\ntype: short\ndimension: 3\nsizes: 9 7 5\nencoding: gzip\n"
              "endian: big\nspace: left-posterior-superior\n"
              "space directions: (0.3,0.4,0) (0,0.75,0) (0,0,2)\n"
              "space origin: (0,0,0)\n\n")
    path = os.path.join(out_dir, "attached.nrrd")
    with open(path, "wb") as f:
        f.write(header.encode() + data)
    out["attached.nrrd"] = dict(describe(values.astype(np.float64), [0.5, 0.75, 2.0]),
                                path=path, format="nrrd")
    # Detached header beside its raw float data, 16-byte skip, spacings.
    values = rng.normal(size=(6, 5, 4)).astype(np.float32)
    with open(os.path.join(out_dir, "detached.raw"), "wb") as f:
        f.write(b"\x00" * 16 + values.transpose(2, 1, 0).astype("<f4").tobytes())
    path = os.path.join(out_dir, "detached.nhdr")
    with open(path, "w") as f:
        f.write("NRRD0004\ntype: float\ndimension: 3\nsizes: 6 5 4\nencoding: raw\n"
                "endian: little\nspacings: 1.5 1 0.25\nbyte skip: 16\n"
                "data file: detached.raw\n")
    out["detached.nhdr"] = dict(describe(values.astype(np.float64), [1.5, 1.0, 0.25]),
                                path=path, format="nrrd")
    with open(os.path.join(out_dir, "escape.nhdr"), "w") as f:
        f.write("NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n"
                "data file: ../escape.raw\n")
    return out


def vdb_file(out_dir):
    rng = np.random.default_rng(11)
    dense = np.zeros((14, 12, 10), dtype=np.float32)
    dense[2:12, 3:10, 1:8] = rng.uniform(0.1, 2.0, size=(10, 7, 7)).astype(np.float32)
    grid = vdb.FloatGrid()
    grid.name = "density"
    grid.copyFromArray(dense, ijk=(5, -4, 20))
    grid.transform = vdb.createLinearTransform(
        [[0.5, 0, 0, 0], [0, 0.25, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1]])
    path = os.path.join(out_dir, "density.vdb")
    vdb.write(path, grids=[grid])
    lo, hi = grid.evalActiveVoxelBoundingBox()
    shape = tuple(h - l + 1 for l, h in zip(lo, hi))
    active = np.zeros(shape, dtype=np.float32)
    grid.copyToArray(active, ijk=lo)
    entry = describe(active.astype(np.float64), grid.transform.voxelSize())
    entry.update({"path": path, "format": "vdb"})
    return {"density.vdb": entry}


def main():
    out_dir = sys.argv[1]
    os.makedirs(out_dir, exist_ok=True)
    expected = {}
    expected.update(nifti_expectations())
    expected.update(dicom_expectations())
    expected.update(dicom_series(out_dir))
    expected.update(nrrd_files(out_dir))
    expected.update(vdb_file(out_dir))
    with open(os.path.join(out_dir, "expected.json"), "w") as f:
        json.dump(expected, f, indent=1)


if __name__ == "__main__":
    main()
