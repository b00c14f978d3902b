#!/usr/bin/env python3
"""Writes the fuzzers' seed corpus (tests/fuzz/corpus/<target>/): small, meaningful inputs,
valid ones and the edge cases the parsers refuse. Deterministic; the output is committed, so
CI never runs this. Run: /usr/bin/python3 tests/fuzz/make_seeds.py (pydicom, if installed,
adds a real DICOM file to fuzz_dicom_check's seeds)."""
import gzip
import json
import os
import struct
import zlib

HERE = os.path.dirname(os.path.abspath(__file__))


def write(target, name, data):
    folder = os.path.join(HERE, "corpus", target)
    os.makedirs(folder, exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    with open(os.path.join(folder, name), "wb") as f:
        f.write(data)


# -- scene documents ---------------------------------------------------------------------
SCENES = {
    "minimal.json": '{"volume": {"builtin": "cloud"}}',
    "readme.json": """{
  "volume": {"builtin": "cloud", "size": 128},
  "camera": {"projection": "perspective", "position": [2, 1.5, 2.5], "target": [0, 0, 0],
             "up": [0, 1, 0], "fov_y_deg": 30},
  "light": {"type": "directional", "direction": [0.6, 0.8, 0.3], "color": [1, 1, 1],
            "intensity": 2.5, "ambient": 0.15},
  "transfer_function": {"points": [{"value": 0, "opacity": 0}, {"value": 1, "opacity": 0.15}]},
  "phase": {"model": "hg", "g": 0.6, "normalization": "renormalized", "g_source": "constant"},
  "image": {"width": 512, "height": 512, "format": "png", "background": [0, 0, 0, 0]},
  "quality": {"max_error": 0.01}
}""",
    "full.json": """{
  "volume": {"builtin": "shell", "size": 32},
  "camera": {"projection": "orthographic", "position": [0, 0, 4], "target": [0.5, 0, 0],
             "up": [0, 0.5, 0], "fov_y_deg": 45, "height": 2.5},
  "light": {"type": "directional", "direction": [0, 0, 2], "color": [1, 0.5, 0.25],
            "intensity": 3, "ambient": 0.1},
  "transfer_function": {"points": [
      {"value": 0.8, "color": [1, 0, 0], "opacity": 0.9, "g": -0.3},
      {"value": 0.1}],
    "opacity_unit_distance": 0.02},
  "phase": {"model": "mie", "g": -0.5, "normalization": "normalized",
            "g_source": "one_minus_alpha"},
  "image": {"width": 320, "height": 200, "format": "exr", "background": [0.1, 0.2, 0.3, 0.5],
            "exposure": 2},
  "quality": {"slices": 128, "light_resolution": 512, "precision": "float16",
              "max_error": 0.05}
}""",
    "mie_preset.json": '{"volume": {"builtin": "cloud"}, "phase": {"model": "mie", '
                       '"normalization": "renormalized", "mie": {"preset": "glory"}, '
                       '"hg_weight": 0.3, "g": 0.8}}',
    "mie_table.json": '{"volume": {"id": "sha256:0a1B_c-D"}, "phase": {"model": "mie", '
                      '"mie": {"table": "abc123"}}}',
    "mie_droplets.json": '{"volume": {"builtin": "cloud"}, "phase": {"model": "mie", "mie": '
                         '{"radius_um": 5, "distribution": "lognormal", "sigma_ln": 0.2, '
                         '"wavelengths": 200, "wavelength_nm": [380, 780], "nodes": 16, '
                         '"temperature_c": 10}}}',
    "mie_gamma_index.json": '{"volume": {"builtin": "cloud"}, "phase": {"model": "mie", "mie": '
                            '{"radius_um": 2.5, "distribution": "gamma", "v_eff": 0.1, '
                            '"index": [1.33, 0.0001]}}}',
    "path_volume.json": '{"volume": {"path": "data/head scan.nrrd"}, "image": '
                        '{"format": "jpg", "width": 1, "height": 4096}}',
    "isotropic.json": '{"volume": {"builtin": "box", "size": 512}, "phase": {"model": '
                      '"isotropic"}, "quality": {"precision": "float32"}}',
    "tf_g.json": '{"volume": {"builtin": "cloud"}, "phase": {"g_source": "transfer_function"},'
                 ' "transfer_function": {"points": [{"value": -1e6, "g": 0.99}, '
                 '{"value": 1e6, "g": -0.99, "opacity": 1}]}}',
    "bad_duplicate_key.json": '{"volume": {"builtin": "cloud"}, "volume": {"builtin": "box"}}',
    "bad_unknown.json": '{"volume": {"builtin": "cloud"}, "camera": {"zoom": 2}}',
    "bad_type.json": '{"volume": {"builtin": "cloud"}, "image": {"width": "512"}}',
    "bad_range.json": '{"volume": {"builtin": "cloud", "size": 100000}, "light": '
                      '{"direction": [0, 0, 0]}}',
    "bad_tf_equal.json": '{"volume": {"builtin": "cloud"}, "transfer_function": {"points": '
                         '[{"value": 0.5}, {"value": 0.5}]}}',
    "bad_nested.json": '[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[{"volume": 1}]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]',
    "bad_truncated.json": '{"volume": {"builtin": "clo',
    "bad_numbers.json": '{"volume": {"builtin": "cloud", "size": 1e400}, "camera": '
                        '{"fov_y_deg": -0.0, "position": [1e308, -1e308, 5e-324]}}',
    "bad_unicode.json": '{"volume": {"path": "\\u0000\\ud800..\\/etc/passwd"}}',
    "volume_description.json": '{"id": "abc", "dims": [4, 3, 2], "spacing": [1, 1, 2.5], '
                               '"dtype": "uint16", "range": [0, 100], "format": "nrrd"}',
    "clip.json": '{"volume": {"builtin": "box"}, "clip": {"box": {"min": [-0.5, -0.2, -0.5], '
                 '"max": [0.1, 0.5, 0.5], "space": "voxel"}, "planes": [{"point": [0, 0, 0], '
                 '"normal": [-1, 0, 0.3]}], "shadows": "keep"}}',
    "bad_clip.json": '{"volume": {"builtin": "box"}, "clip": {"box": {"min": [0, 0, 0], '
                     '"max": [0, 1, 1]}, "planes": [{"point": [0, 0, 0], "normal": [0, 0, 0]}]}}',
    "chromatic.json": '{"volume": {"builtin": "cloud"}, "transfer_function": {"points": '
                      '[{"value": 0, "opacity": 0}, {"value": 1, "opacity": 0.2}], '
                      '"extinction_color": [1, 2, 4]}}',
    "mie_spectral.json": '{"volume": {"builtin": "cloud"}, "phase": {"model": "mie", "mie": '
                         '{"radius_um": 0.1, "wavelengths": 41, "extinction": "spectral"}}}',
    "bad_chromatic.json": '{"volume": {"builtin": "cloud"}, "transfer_function": '
                          '{"extinction_color": [1, 1, 65]}, "phase": {"model": "mie", "mie": '
                          '{"preset": "fog", "extinction": "spectral"}}}',
    "surface.json": '{"volume": {"builtin": "sphere"}, "surface": {"weight": 0.8, "gradient": 0.1, '
                    '"specular": 0.3, "shininess": 40}}',
    "lights.json": '{"volume": {"builtin": "cloud"}, "lights": [{"direction": [0, 1, 0], '
                   '"color": [1, 0.5, 0.2], "ambient": 0.1}, {"direction": [1, 0, 0], '
                   '"intensity": 2, "shadows": false}]}',
    "point_lights.json": '{"volume": {"builtin": "cloud"}, "lights": [{"type": "point", '
                         '"position": [0.05, 0.1, 0], "falloff": "none"}, {"type": "spot", '
                         '"position": [1, 1, 1], "target": [0, 0, 0], "cone_angle_deg": 40, '
                         '"cone_softness": 0.3}]}',
    "bad_spot.json": '{"volume": {"builtin": "cloud"}, "light": {"type": "spot", "position": '
                     '[1, 1, 1], "target": [1, 1, 1], "cone_angle_deg": 0, "direction": [0, 1, 0]}}',
    "phase_curve.json": '{"angles_deg": [0, 90, 180], "values": [[1, 0.5, 0.25]]}',
    "error_body.json": '{"error": {"code": "invalid_value", "message": "no", "field": "x"}}',
}
for name, text in SCENES.items():
    write("fuzz_scene_json", name, text)

# -- JSON request bodies (fuzz_http_body: whole scenes, merge patches and scene parts) ---
BODIES = dict(SCENES)
BODIES.update({
    "patch_camera.json": '{"camera": {"position": [0, 0, 3], "fov_y_deg": 40}}',
    "patch_remove.json": '{"phase": null, "quality": {"max_error": 0.02}}',
    "part_light.json": '{"type": "directional", "direction": [0, 1, 0], "intensity": 2}',
    "part_points.json": '{"points": [{"value": 0, "color": [1, 1, 1], "opacity": 0}]}',
    "phase_request.json": '{"phase": {"model": "hg", "g": 0.5}, "samples": 19}',
    "bad_overflow.json": '{"camera": {"fov_y_deg": 1e400}}',
    "bad_overflow_negative.json": '[-1.8e308]',
    "bad_overflow_top.json": '1e999',
    "bad_unpaired.json": '{"camera": "\\udc00"}',
    "bad_bom.json": '\ufeff{"volume": {"builtin": "cloud"}}',
    "bad_empty.json": '',
})
for name, text in BODIES.items():
    write("fuzz_http_body", name, text)

# -- phase tables ------------------------------------------------------------------------
TABLES = {
    "rgb_header.csv": "# MiePlot export\nangle,r,g,b\n0,1,2,3\n90,0.5,0.5,0.5\n180,0.1,0.2,0.3\n",
    "rgb_bare.tsv": "0\t1\t1\t1\n180\t2\t2\t2\n",
    "grey.txt": "0 5\n45 1e-1\n180 +2\n",
    "spectral.csv": "theta; 450 nm; 550nm; 650\n0;1;1;1\n180;1;1;1\n",
    "names.csv": "Angle, Red, Green, Blue\r\n0, 1, 1, 1\r\n180, 1, 1, 1\r\n",
    "spectral.json": '{"header": ["angle", 450, 650], "rows": [[0, 1, 2], [30, 0.5, 0.5], [180, 1, 0]]}',
    "rows_only.json": '{"rows": [[0, 1], [180, 2]]}',
    "bad_unsorted.csv": "0,1,1,1\n90,1,1,1\n60,1,1,1\n180,1,1,1\n",
    "bad_negative.csv": "0,1,-1,1\n180,1,1,1\n",
    "bad_span.csv": "1,1,1,1\n179,1,1,1\n",
    "bad_columns.csv": "0,1,1\n180,1,1\n",
    "bad_nan.csv": "0,nan,1,1\n180,inf,1,1\n",
    "bad_wavelengths.csv": "angle, 650, 450\n0,1,1\n180,1,1\n",
    "bad_json.json": '{"header": ["angle", "r"], "rows": [[0, "1"], [180]]}',
    "bad_huge_numbers.csv": "0,1e400,1,1\n180,1,1,1\n",
}
for name, text in TABLES.items():
    write("fuzz_phase_table", name, text)

# -- volumes -----------------------------------------------------------------------------
def nrrd(fields, data=b"", magic="NRRD0004"):
    return (magic + "\n" + fields + "\n").encode() + data


def fields(type_, encoding="raw", endian="little", sizes="4 3 2", extra=""):
    return (f"type: {type_}\ndimension: 3\nsizes: {sizes}\nencoding: {encoding}\n"
            f"endian: {endian}\n" + extra)


u8 = bytes(range(24))
write("fuzz_volume_header", "nrrd_uchar.nrrd", nrrd(fields("uchar"), u8))
write("fuzz_volume_header", "nrrd_short_big.nrrd",
      nrrd(fields("short", endian="big"), struct.pack(">24h", *range(-12, 12))))
write("fuzz_volume_header", "nrrd_float_spacings.nrrd",
      nrrd(fields("float", extra="spacings: 1 1 2.5\n"), struct.pack("<24f", *range(24))))
write("fuzz_volume_header", "nrrd_double_dirs.nrrd",
      nrrd(fields("double", extra="space: right-anterior-superior\n"
                  "space directions: (0.5,0,0) (0,0.5,0) (0,0,2)\n"),
           struct.pack("<24d", *range(24)), magic="NRRD0005"))
write("fuzz_volume_header", "nrrd_gzip.nrrd",
      nrrd(fields("ushort", encoding="gzip"), gzip.compress(struct.pack("<24H", *range(24)), 9, mtime=0)))
write("fuzz_volume_header", "nrrd_4d.nrrd",
      nrrd("type: int\ndimension: 4\nsizes: 1 4 3 2\nencoding: raw\nendian: little\n",
           struct.pack("<24i", *range(24))))
write("fuzz_volume_header", "nrrd_crlf_comment.nrrd",
      b"NRRD0005\r\n# a comment\r\ncontent: test\r\nType: uchar\r\ndimension: 3\r\n"
      b"sizes: 4 3 2\r\nencoding: raw\r\n\r\n" + u8)
write("fuzz_volume_header", "nrrd_detached.nhdr",
      nrrd(fields("uchar", sizes="16 16 16") + "data file: d.raw\n"))
write("fuzz_volume_header", "nrrd_detached_escape.nhdr",
      nrrd(fields("uchar", sizes="16 16 16") + "data file: ../secret.raw\n"))
write("fuzz_volume_header", "nrrd_list.nhdr", nrrd(fields("uchar") + "data file: LIST\nd.raw\n"))
write("fuzz_volume_header", "nrrd_huge.nrrd", nrrd(fields("float", sizes="65536 65536 65536"), u8))
write("fuzz_volume_header", "nrrd_downsample.nrrd",
      nrrd(fields("uchar", encoding="gzip", sizes="300 2 2"), gzip.compress(bytes(1200), 9, mtime=0)))
write("fuzz_volume_header", "nrrd_short_data.nrrd", nrrd(fields("uint"), u8))
write("fuzz_volume_header", "nrrd_nan.nrrd",
      nrrd(fields("float", sizes="2 1 1"), struct.pack("<2f", float("nan"), 1.0)))


def nifti1(dims, datatype, bitpix, data, pixdim=(1, 1, 1, 1), slope=0.0, inter=0.0, big=False,
           magic=b"n+1\0"):
    e = ">" if big else "<"
    h = bytearray(348)
    struct.pack_into(e + "i", h, 0, 348)
    dim = [len(dims)] + list(dims) + [1] * (7 - len(dims))
    struct.pack_into(e + "8h", h, 40, *dim)
    struct.pack_into(e + "hh", h, 70, datatype, bitpix)
    struct.pack_into(e + "8f", h, 76, 1.0, *(list(pixdim[:3]) + [1] * 4))
    struct.pack_into(e + "fff", h, 108, 352.0, slope, inter)
    h[344:348] = magic
    return bytes(h) + bytes(4) + data


def nifti2(dims, datatype, bitpix, data, pixdim=(1, 1, 1, 1), slope=0.0, inter=0.0, big=False):
    e = ">" if big else "<"
    h = bytearray(540)
    struct.pack_into(e + "i", h, 0, 540)
    h[4:12] = b"n+2\0\r\n\x1a\n"
    struct.pack_into(e + "hh", h, 12, datatype, bitpix)
    dim = [len(dims)] + list(dims) + [1] * (7 - len(dims))
    struct.pack_into(e + "8q", h, 16, *dim)
    struct.pack_into(e + "8d", h, 104, 1.0, *(list(pixdim[:3]) + [1] * 4))
    struct.pack_into(e + "qdd", h, 168, 544, slope, inter)
    return bytes(h) + bytes(4) + data


write("fuzz_volume_header", "nifti1_u8.nii", nifti1((4, 3, 2), 2, 8, u8))
write("fuzz_volume_header", "nifti1_i16_big_scaled.nii",
      nifti1((4, 3, 2), 4, 16, struct.pack(">24h", *range(24)), (0.5, 0.5, 2), 2.0, -1.0, big=True))
write("fuzz_volume_header", "nifti1_f32_4d.nii",
      nifti1((2, 2, 2, 2), 16, 32, struct.pack("<16f", *range(16))))
write("fuzz_volume_header", "nifti1_f64.nii", nifti1((2, 2, 2), 64, 64, struct.pack("<8d", *range(8))))
write("fuzz_volume_header", "nifti1_u8.nii.gz",
      gzip.compress(nifti1((4, 3, 2), 2, 8, u8), 9, mtime=0))
write("fuzz_volume_header", "nifti1_two_members.nii.gz",
      gzip.compress(nifti1((4, 3, 2), 2, 8, u8)[:300], 9, mtime=0) +
      gzip.compress(nifti1((4, 3, 2), 2, 8, u8)[300:], 9, mtime=0))
write("fuzz_volume_header", "nifti1_truncated.nii.gz",
      gzip.compress(nifti1((4, 3, 2), 2, 8, u8), 9, mtime=0)[:-12])
write("fuzz_volume_header", "nifti1_zlib.nii.gz", zlib.compress(nifti1((4, 3, 2), 2, 8, u8)))
write("fuzz_volume_header", "nifti1_huge.nii", nifti1((32767, 32767, 32767), 16, 32, b""))
write("fuzz_volume_header", "nifti2_u16.nii", nifti2((4, 3, 2), 512, 16, struct.pack("<24H", *range(24))))
write("fuzz_volume_header", "nifti2_i64_big.nii",
      nifti2((2, 2, 2), 1024, 64, struct.pack(">8q", *range(8)), big=True))
write("fuzz_volume_header", "nifti2_f32.nii.gz",
      gzip.compress(nifti2((2, 2, 2, 3), 16, 32, struct.pack("<24f", *range(24)), slope=0.5), 9, mtime=0))
write("fuzz_volume_header", "raw_u8.raw", b"raw 4,3,2 uint8 1,1,2.5 little\n" + u8)
write("fuzz_volume_header", "raw_u16_big.raw", b"raw 4,3,2 uint16 - big\n" + struct.pack(">24H", *range(24)))
write("fuzz_volume_header", "raw_i16.raw", b"raw 2,2,2 int16\n" + struct.pack("<8h", *range(-4, 4)))
write("fuzz_volume_header", "raw_f32.raw", b"raw 2,2,2 float32 0.5,0.5,0.5 little\n" + struct.pack("<8f", *range(8)))
write("fuzz_volume_header", "raw_short.raw", b"raw 4,4,4 float32\n" + bytes(10))
write("fuzz_volume_header", "raw_bad_dims.raw", b"raw 65536,65536,65536 float32\n" + bytes(8))
write("fuzz_volume_header", "raw_downsample.raw", b"raw 40,33,1 uint8 1,1,1 little\n" + bytes(i % 251 for i in range(1320)))
write("fuzz_volume_header", "unknown.bin", b"\x00\x01\x02\x03 not a volume")

# -- DICOM -------------------------------------------------------------------------------
def element(group, elem, vr, value, little=True, explicit=True):
    e = "<" if little else ">"
    tag = struct.pack(e + "HH", group, elem)
    if not explicit:
        return tag + struct.pack(e + "I", len(value)) + value
    if vr in ("OB", "OW", "SQ", "UN", "UT", "OF"):
        return tag + vr.encode() + b"\0\0" + struct.pack(e + "I", len(value)) + value
    return tag + vr.encode() + struct.pack(e + "H", len(value)) + value


def ui(s):
    b = s.encode()
    return b + (b"\0" if len(b) % 2 else b"")


def part10(ts, dataset):
    meta_body = (element(2, 1, "OB", b"\0\1") + element(2, 2, "UI", ui("1.2.840.10008.5.1.4.1.1.7")) +
                 element(2, 3, "UI", ui("1.2.3.4")) + element(2, 0x10, "UI", ui(ts)))
    meta = element(2, 0, "UL", struct.pack("<I", len(meta_body))) + meta_body
    return bytes(128) + b"DICM" + meta + dataset


def image(little=True, explicit=True):
    e = "<" if little else ">"
    el = lambda g, n, vr, v: element(g, n, vr, v, little, explicit)
    return (el(0x0008, 0x0060, "CS", b"OT") +
            el(0x0028, 0x0002, "US", struct.pack(e + "H", 1)) +
            el(0x0028, 0x0004, "CS", b"MONOCHROME2 ") +
            el(0x0028, 0x0010, "US", struct.pack(e + "H", 2)) +
            el(0x0028, 0x0011, "US", struct.pack(e + "H", 2)) +
            el(0x0028, 0x0100, "US", struct.pack(e + "H", 16)) +
            el(0x0028, 0x0101, "US", struct.pack(e + "H", 16)) +
            el(0x0028, 0x0103, "US", struct.pack(e + "H", 0)) +
            el(0x7FE0, 0x0010, "OW", struct.pack(e + "4H", 1, 2, 3, 4)))


write("fuzz_dicom_check", "explicit_le.dcm", part10("1.2.840.10008.1.2.1", image()))
write("fuzz_dicom_check", "implicit_le.dcm", part10("1.2.840.10008.1.2", image(explicit=False)))
write("fuzz_dicom_check", "explicit_be.dcm", part10("1.2.840.10008.1.2.2", image(little=False)))
item = element(0x0008, 0x0100, "SH", b"T-1 ")
seq_defined = (element(0x0008, 0x1110, "SQ", struct.pack("<HHI", 0xFFFE, 0xE000, len(item)) + item))
seq_undefined = (struct.pack("<HH", 0x0008, 0x1115) + b"SQ\0\0" + struct.pack("<I", 0xFFFFFFFF) +
                 struct.pack("<HHI", 0xFFFE, 0xE000, 0xFFFFFFFF) + item +
                 struct.pack("<HHI", 0xFFFE, 0xE00D, 0) + struct.pack("<HHI", 0xFFFE, 0xE0DD, 0))
write("fuzz_dicom_check", "sequences.dcm",
      part10("1.2.840.10008.1.2.1", seq_defined + seq_undefined + image()))
encapsulated = (struct.pack("<HH", 0x7FE0, 0x0010) + b"OB\0\0" + struct.pack("<I", 0xFFFFFFFF) +
                struct.pack("<HHI", 0xFFFE, 0xE000, 0) +
                struct.pack("<HHI", 0xFFFE, 0xE000, 4) + b"\xff\xd8\xff\xd9" +
                struct.pack("<HHI", 0xFFFE, 0xE0DD, 0))
write("fuzz_dicom_check", "encapsulated.dcm", part10("1.2.840.10008.1.2.4.50", image()[:-20] + encapsulated))
write("fuzz_dicom_check", "cut_short.dcm", part10("1.2.840.10008.1.2.1", image())[:-5])
write("fuzz_dicom_check", "no_preamble.dcm", b"DICM" + image())
try:
    import io
    import numpy as np
    import pydicom
    from pydicom.dataset import FileDataset, FileMetaDataset
    from pydicom.uid import ExplicitVRLittleEndian, generate_uid
    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.2"
    meta.MediaStorageSOPInstanceUID = "1.2.3.4.5"
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    ds = FileDataset("x.dcm", {}, file_meta=meta, preamble=b"\0" * 128)
    ds.SOPClassUID = meta.MediaStorageSOPClassUID
    ds.Modality = "CT"
    ds.Rows, ds.Columns = 4, 3
    ds.PixelSpacing = [0.5, 0.5]
    ds.SliceThickness = 2
    ds.ImagePositionPatient = [0, 0, 0]
    ds.ImageOrientationPatient = [1, 0, 0, 0, 1, 0]
    ds.RescaleSlope, ds.RescaleIntercept = 1, -1024
    ds.SamplesPerPixel = 1
    ds.PhotometricInterpretation = "MONOCHROME2"
    ds.BitsAllocated = ds.BitsStored = 16
    ds.HighBit = 15
    ds.PixelRepresentation = 1
    ds.PixelData = np.arange(12, dtype=np.int16).tobytes()
    out = io.BytesIO()
    ds.is_little_endian, ds.is_implicit_VR = True, False
    ds.save_as(out, write_like_original=False)
    write("fuzz_dicom_check", "pydicom_ct.dcm", out.getvalue())
except ImportError:
    pass
