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


SEG_SOP_CLASS = "1.2.840.10008.5.1.4.1.1.66.4"


def write_seg(path, like, segments, frames, rows, columns, pixel_spacing, orientation,
              spacing_between=None, fractional=False):
    """A DICOM SEG written by pydicom from the standard's modules (PS3.3 A.51): `segments`
    [(number, label, cielab)], `frames` [(segment number, position, pixels[rows, columns])],
    BINARY pixels packed least significant bit first across frames, FRACTIONAL as uint8."""
    from pydicom.dataset import Dataset, FileMetaDataset
    from pydicom.sequence import Sequence
    from pydicom.uid import ExplicitVRLittleEndian, generate_uid
    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID = SEG_SOP_CLASS
    meta.MediaStorageSOPInstanceUID = generate_uid(entropy_srcs=[path])
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    ds = Dataset()
    ds.file_meta = meta
    ds.SOPClassUID = SEG_SOP_CLASS
    ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
    ds.Modality = "SEG"
    ds.SeriesInstanceUID = generate_uid(entropy_srcs=[path, "series"])
    ds.StudyInstanceUID = like.StudyInstanceUID
    ds.FrameOfReferenceUID = like.FrameOfReferenceUID
    ds.SamplesPerPixel = 1
    ds.PhotometricInterpretation = "MONOCHROME2"
    ds.Rows, ds.Columns = rows, columns
    ds.NumberOfFrames = len(frames)
    ds.BitsAllocated = ds.BitsStored = 8 if fractional else 1
    ds.HighBit = 7 if fractional else 0
    ds.PixelRepresentation = 0
    ds.SegmentationType = "FRACTIONAL" if fractional else "BINARY"
    if fractional:
        ds.SegmentationFractionalType = "PROBABILITY"
        ds.MaximumFractionalValue = 255
    items = []
    for number, label, lab in segments:
        item = Dataset()
        item.SegmentNumber = number
        item.SegmentLabel = label
        item.SegmentAlgorithmType = "MANUAL"
        item.RecommendedDisplayCIELabValue = list(lab)
        items.append(item)
    ds.SegmentSequence = Sequence(items)
    shared = Dataset()
    plane = Dataset()
    plane.ImageOrientationPatient = [f"{v:.6f}" for v in orientation]
    measures = Dataset()
    measures.PixelSpacing = [f"{v:.6f}" for v in pixel_spacing]
    measures.SliceThickness = "1.0"
    if spacing_between:
        measures.SpacingBetweenSlices = f"{spacing_between:.6f}"
    shared.PlaneOrientationSequence = Sequence([plane])
    shared.PixelMeasuresSequence = Sequence([measures])
    ds.SharedFunctionalGroupsSequence = Sequence([shared])
    per_frame = []
    for number, position, _ in frames:
        item = Dataset()
        where = Dataset()
        where.ImagePositionPatient = [f"{v:.6f}" for v in position]
        which = Dataset()
        which.ReferencedSegmentNumber = number
        item.PlanePositionSequence = Sequence([where])
        item.SegmentIdentificationSequence = Sequence([which])
        per_frame.append(item)
    ds.PerFrameFunctionalGroupsSequence = Sequence(per_frame)
    stack = np.stack([pixels for _, _, pixels in frames]).astype(np.uint8)
    data = stack.tobytes() if fractional else np.packbits(stack.ravel(), bitorder="little").tobytes()
    ds.PixelData = data + (b"\0" if len(data) % 2 else b"")
    ds["PixelData"].VR = "OB"
    ds.save_as(path, write_like_original=False)


def label_entry(path, labels, spacing, origin, axes, segments):
    """The label map a SEG must load as, indexed labels[x, y, z], beside it as raw uint8."""
    raw = path + ".labels"
    with open(raw, "wb") as f:
        f.write(np.ascontiguousarray(np.transpose(labels, (2, 1, 0))).astype(np.uint8).tobytes())
    return {"path": path, "format": "dicom-seg", "labels": raw, "dims": list(labels.shape),
            "spacing": [float(v) for v in spacing], "origin": [float(v) for v in origin],
            "axes": [[float(v) for v in a] for a in axes], "segments": segments}


def dicom_segmentations(out_dir):
    out = {}
    # dcmqi's real SEGs (pydicom's test data), one frame of a liver, both byte orders.
    for name in ["liver_1frame.dcm", "liver_expb_1frame.dcm"]:
        path = os.path.join(PYDICOM_DATA, name)
        ds = pydicom.dcmread(path)
        pixels = ds.pixel_array.astype(np.uint8)[np.newaxis]  # (frame, row, column)
        measures = ds.SharedFunctionalGroupsSequence[0].PixelMeasuresSequence[0]
        row_spacing, column_spacing = (float(v) for v in measures.PixelSpacing)
        o = [float(v) for v in
             ds.SharedFunctionalGroupsSequence[0].PlaneOrientationSequence[0]
             .ImageOrientationPatient]
        position = [float(v) for v in
                    ds.PerFrameFunctionalGroupsSequence[0].PlanePositionSequence[0]
                    .ImagePositionPatient]
        labels = np.transpose(pixels * int(ds.SegmentSequence[0].SegmentNumber), (2, 1, 0))
        entry = label_entry(path, labels,
                            [column_spacing, row_spacing, float(measures.SpacingBetweenSlices)],
                            position, [o[:3], o[3:], list(np.cross(o[:3], o[3:]))],
                            [{"label": int(s.SegmentNumber), "name": str(s.SegmentLabel)}
                             for s in ds.SegmentSequence])
        entry["frame_of_reference"] = str(ds.FrameOfReferenceUID)
        out[name] = entry

    # A SEG drawn on the six-slice CT series (ct_series), with only the frames that hold
    # something, in no particular order: segment 1 a disc on slices 1-3, segment 3 a square on
    # slices 2 and 4 that overlaps the disc on slice 2 (3 wins there).
    ct = [pydicom.dcmread(os.path.join(out_dir, "ct_series", f))
          for f in sorted(os.listdir(os.path.join(out_dir, "ct_series"))) if f.endswith(".dcm")]
    o = [float(v) for v in ct[0].ImageOrientationPatient]
    normal = np.cross(o[:3], o[3:])
    ct.sort(key=lambda d: float(np.dot([float(v) for v in d.ImagePositionPatient], normal)))
    rows, columns = int(ct[0].Rows), int(ct[0].Columns)
    yy, xx = np.mgrid[0:rows, 0:columns]
    disc = ((xx - 60) ** 2 + (yy - 70) ** 2 <= 20 ** 2).astype(np.uint8)
    square = ((xx >= 70) & (xx < 100) & (yy >= 50) & (yy < 75)).astype(np.uint8)
    position = [[float(v) for v in d.ImagePositionPatient] for d in ct]
    frames = [(3, position[4], square), (1, position[2], disc), (1, position[1], np.roll(disc, 5, 1)),
              (3, position[2], square), (1, position[3], np.roll(disc, -4, 0))]
    labels = np.zeros((6, rows, columns), np.uint8)  # (slice, row, column)
    for number, p, pixels in frames:
        k = position.index(p)
        labels[k] = np.maximum(labels[k], pixels * number)
    hidden = int((disc & square).sum())
    seg_path = os.path.join(out_dir, "ct_series_seg.dcm")
    write_seg(seg_path, ct[0], [(3, "Vessel", (30000, 20000, 45000)),
                                (1, "Tumour", (53000, 40000, 30000))],
              frames, rows, columns, [float(v) for v in ct[0].PixelSpacing], o)
    ps = [float(v) for v in ct[0].PixelSpacing]
    out["ct_series_seg.dcm"] = label_entry(
        seg_path, np.transpose(labels, (2, 1, 0)), [ps[1], ps[0], 2.5], position[0],
        [o[:3], o[3:], list(normal)],
        [{"label": 1, "name": "Tumour", "hidden_voxels": hidden}, {"label": 3, "name": "Vessel"}])

    # Its own grid: 5 x 3 frames (15 bits: frames do not start on a byte) at slices 0, 2 and 3
    # of planes 1.5 mm apart, slice 1 left out; and the same as FRACTIONAL, 8 bits each.
    rng = np.random.default_rng(5)
    small = [rng.integers(0, 2, (3, 5)).astype(np.uint8) for _ in range(3)]
    base = np.array([10.0, -20.0, 30.0])
    tilted = [0.0, 0.8, 0.6, 1.0, 0.0, 0.0]
    n = np.cross(tilted[:3], tilted[3:])
    small_frames = [(2, list(base + n * 1.5 * k), pixels) for k, pixels in zip([3, 0, 2], small)]
    small_labels = np.zeros((4, 3, 5), np.uint8)
    for (_, _, pixels), k in zip(small_frames, [3, 0, 2]):
        small_labels[k] = pixels * 2
    for name, fractional in [("small_seg.dcm", False), ("small_seg_fractional.dcm", True)]:
        path = os.path.join(out_dir, name)
        frames_here = small_frames
        if fractional:  # 128 and above of 255 is inside; 127 is not
            frames_here = [(s, p, np.where(px > 0, 128 + 60 * px, 127 * (1 - px)))
                           for s, p, px in small_frames]
        write_seg(path, ct[0], [(2, "Lesion", (50000, 30000, 35000))], frames_here, 3, 5,
                  [0.5, 0.75], tilted, spacing_between=1.5, fractional=fractional)
        out[name] = label_entry(path, np.transpose(small_labels, (2, 1, 0)), [0.75, 0.5, 1.5],
                                list(base), [tilted[:3], tilted[3:], list(n)],
                                [{"label": 2, "name": "Lesion"}])
    return out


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
    expected.update(dicom_segmentations(out_dir))
    expected.update(nrrd_files(out_dir))
    expected.update(vdb_file(out_dir))
    with open(os.path.join(out_dir, "expected.json"), "w") as f:
        json.dump(expected, f, indent=1)


if __name__ == "__main__":
    main()
