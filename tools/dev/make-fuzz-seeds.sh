#!/usr/bin/env bash
# Writes the fuzz seeds:
# - fuzz/seeds/ivga/: the golden files and two small generated assets
#   (raw-stored, compact-only grids), all under 8 KiB, so that libFuzzer
#   starts from files that pass every check;
# - fuzz/seeds/ply/ and fuzz/seeds/xyz/: tiny scans (under 2 KiB each) that
#   the readers accept, one per feature: the three PLY encodings, faces,
#   triangle strips, lists inside vertices, range grids, ivga's origin and
#   normal_source; XYZ comments, CRLF, CSV headers, a PTS count line. Each
#   XYZ seed starts with the target's options byte (see
#   fuzz/fuzz_targets/xyz.rs: bit 7 .pts, bits 3-6 span size, bits 0-2
#   columns; 0 = .xyz, detected layout).
set -euo pipefail
cd "$(dirname "$0")/../.."
mkdir -p fuzz/seeds/ivga
cp fixtures/golden/v1.1.ivga fuzz/seeds/ivga/golden.ivga
cp fixtures/golden/v1.1-minimal.ivga fuzz/seeds/ivga/minimal.ivga
IVGA_SEEDS=fuzz/seeds/ivga cargo test --test format_golden write_fuzz_seeds -- --exact
ls -l fuzz/seeds/ivga

mkdir -p fuzz/seeds/ply fuzz/seeds/xyz
python3 - <<'PY'
import struct

def ply(fmt, comments, elements):
    """elements: [(name, [(type, name)], [row values])]; list values are
    (count_type, item_type, [items]) tuples."""
    codes = {"char": "b", "uchar": "B", "short": "h", "ushort": "H",
             "int": "i", "uint": "I", "float": "f", "double": "d"}
    h = "ply\nformat %s 1.0\n" % fmt
    for c in comments:
        h += c + "\n"
    for name, props, rows in elements:
        h += "element %s %d\n" % (name, len(rows))
        for t, n in props:
            h += "property %s %s\n" % (t, n)
    h += "end_header\n"
    out = h.encode()
    end = ">" if fmt == "binary_big_endian" else "<"
    for _, props, rows in elements:
        for row in rows:
            words = []
            for (t, _), v in zip(props, row):
                if t.startswith("list"):
                    ct, it, items = v
                    if fmt == "ascii":
                        words += [str(len(items))] + [str(i) for i in items]
                    else:
                        out += struct.pack(end + codes[ct], len(items))
                        out += b"".join(struct.pack(end + codes[it], i) for i in items)
                elif fmt == "ascii":
                    words.append(repr(v))
                else:
                    out += struct.pack(end + codes[t], v)
            if fmt == "ascii":
                out += (" ".join(words) + "\n").encode()
    return out

XYZ = [("float", "x"), ("float", "y"), ("float", "z")]
NORMALS = [("float", "nx"), ("float", "ny"), ("float", "nz")]
RGB = [("uchar", "red"), ("uchar", "green"), ("uchar", "blue")]
quad = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (1.0, 1.0, 0.0), (0.0, 1.0, 0.5)]
faces = ("face", [("list uchar int", "vertex_indices")],
         [[("uchar", "int", [0, 1, 2])], [("uchar", "int", [0, 1, 2, 3])]])

seeds = {
    "ascii-mesh.ply": ply("ascii", ["comment a quad and a triangle"], [
        ("vertex", XYZ + NORMALS + RGB,
         [list(p) + [0.0, 0.0, 1.0, 10 * i, 20, 30] for i, p in enumerate(quad)]),
        faces]),
    "le-mesh-extra.ply": ply("binary_little_endian", [], [
        ("vertex", XYZ + RGB, [list(p) + [1, 2, 3] for p in quad]),
        faces,
        ("edge", [("int", "vertex1"), ("int", "vertex2")], [[0, 1], [2, 3]])]),
    "be-strips.ply": ply("binary_big_endian", [], [
        ("vertex", [("double", "x"), ("double", "y"), ("double", "z")],
         [list(p) for p in quad]),
        ("tristrips", [("list int int", "vertex_indices")],
         [[("int", "int", [0, 1, 3, 2, -1, 1, 2, 3])]])]),
    "le-ivga-convert.ply": ply("binary_little_endian", [
        "comment converted by ivga", "comment ivga origin 452000.5 5411000.25 300.0"], [
        ("vertex", XYZ + NORMALS + [("uchar", c) for c in ("red", "green", "blue", "alpha")]
         + [("uchar", "normal_source")],
         [list(p) + [0.0, 0.0, 1.0, 255, 255, 255, 255, i % 3] for i, p in enumerate(quad)]),
        faces]),
    "le-vertex-list.ply": ply("binary_little_endian", [], [
        ("vertex", XYZ + [("list uchar ushort", "tags"), ("ushort", "red"),
                          ("ushort", "green"), ("ushort", "blue")],
         [list(p) + [("uchar", "ushort", [7] * i), 65535, 0, 257] for i, p in enumerate(quad)]),
        faces]),
    "ascii-range-grid.ply": ply("ascii", ["obj_info num_cols 3", "obj_info num_rows 2"], [
        ("vertex", XYZ, [[0.0, 0.0, 1.0], [1.0, 0.0, 1.1], [2.0, 0.0, 0.9],
                         [0.0, 1.0, 1.0], [2.0, 1.0, 1.2]]),
        ("range_grid", [("list uchar int", "vertex_indices")],
         [[("uchar", "int", [0])], [("uchar", "int", [1])], [("uchar", "int", [2])],
          [("uchar", "int", [3])], [("uchar", "int", [])], [("uchar", "int", [4])]])]),
    "le-range-grid.ply": ply("binary_little_endian", ["obj_info num_cols 2", "obj_info num_rows 2"], [
        ("vertex", XYZ, [list(p) for p in quad]),
        ("range_grid", [("list uchar int", "vertex_indices")],
         [[("uchar", "int", [i])] for i in range(4)])]),
}
crlf = ply("ascii", ["comment float colours, CRLF"], [
    ("vertex", [("double", "x"), ("double", "y"), ("double", "z"), ("float", "diffuse_red"),
                ("float", "diffuse_green"), ("float", "diffuse_blue")],
     [list(p) + [0.25, 0.5, 1.0] for p in quad]), faces])
seeds["ascii-crlf.ply"] = crlf.replace(b"\n", b"\r\n")

xyz = {
    # (options byte, text)
    "comments.xyz": (0x00, b"# a scan\n1 2 3\n// more\n\n4.5 -6 7e2 # trailing\n8 9 10\n"),
    "normals-crlf.xyz": (0x08, b"0 0 0 0 0 1\r\n1 0 0 0 1 0\r\n1 1 0 1 0 0\r\n0 1 0 0.6 0.8 0\r\n"),
    "csv-header.csv": (0x10, b"x,y,z,r,g,b\n1,2,3,255,0,10\n4,5,6,0,128,255\n7,8,9,1,2,3\n"),
    "scan.pts": (0x80, b"3\n1 2 3 -1200 10 20 30\n4 5 6 300 40 50 60\n7 8 9 2047 70 80 90\n"),
    "bom-nine.xyz": (0x18, b"\xef\xbb\xbf1 2 3 10 20 30 0 0 1\n4 5 6 40 50 60 0 1 0\n7 8 9 70 80 90 1 0 0\n"),
    "columns-override.txt": (0x03, b"1 2 3 0.5 0.25 1\n4 5 6 0 0 0\n7 8 nan 1 1 1\n9 9 9 x 1 1\n"),
}
for name, b in seeds.items():
    assert len(b) < 2048, name
    open("fuzz/seeds/ply/" + name, "wb").write(b)
for name, (pick, b) in xyz.items():
    assert len(b) < 2047, name
    open("fuzz/seeds/xyz/" + name, "wb").write(bytes([pick]) + b)
PY
ls -l fuzz/seeds/ply fuzz/seeds/xyz
