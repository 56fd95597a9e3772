#!/usr/bin/env python3
"""Compares two .ivga assets chunk by chunk on their decoded payloads (the
compressed bytes may differ with the zstd level and still hold the same
content), and META field by field, so that a restructuring can show that
it changed no output but the fields it meant to.

    target/py-venv/bin/python tools/dev/asset_diff.py A.ivga B.ivga [--ignore KEY.PATH ...]

KEY.PATH names a META member to leave out, dotted (`params.simplify.quality`);
`sources` is always compared by hash and size only (paths differ between
working directories). Prints every difference; exit 0 if none, 1 otherwise.
Uses tools/ivga_read.py (the independent reader) for the header, the table
of contents and the payloads.
"""

import json
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import ivga_read  # noqa: E402


def chunks(path):
    with open(path, "rb") as f:
        f.seek(0, 2)
        hdr = ivga_read.read_header(f, f.tell())
        toc = ivga_read.read_toc(f, hdr)
        return hdr, {(e["kind"], e["ident"]): (e, ivga_read.payload(f, e)) for e in toc}


def drop(d, path):
    keys = path.split(".")
    for k in keys[:-1]:
        d = d.get(k) if isinstance(d, dict) else None
        if d is None:
            return
    if isinstance(d, dict):
        d.pop(keys[-1], None)


def walk(a, b, where, out):
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                out.append(f"META {where}{k}: only in {'B' if k not in a else 'A'}")
            else:
                walk(a[k], b[k], f"{where}{k}.", out)
    elif a != b:
        out.append(f"META {where[:-1]}: {json.dumps(a)[:80]} != {json.dumps(b)[:80]}")


def main(argv):
    ignore = [argv[i + 1] for i, x in enumerate(argv) if x == "--ignore" and i + 1 < len(argv)]
    files = [x for i, x in enumerate(argv) if not x.startswith("--") and (i == 0 or argv[i - 1] != "--ignore")]
    if len(files) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    (ha, ca), (hb, cb) = chunks(files[0]), chunks(files[1])
    out = []
    if (ha["version_major"], ha["version_minor"]) != (hb["version_major"], hb["version_minor"]):
        out.append(f"version {ha['version_major']}.{ha['version_minor']} != {hb['version_major']}.{hb['version_minor']}")
    for key in sorted(set(ca) | set(cb)):
        name = f"{key[0].decode(errors='replace')} {key[1]}"
        if key not in ca or key not in cb:
            out.append(f"{name}: only in {'B' if key not in ca else 'A'}")
            continue
        (ea, pa), (eb, pb) = ca[key], cb[key]
        if key[0] == b"META":
            ma, mb = json.loads(pa), json.loads(pb)
            for m in (ma, mb):
                m["sources"] = [{"bytes": s.get("bytes"), "hash": s.get("hash")} for s in m.get("sources", [])]
                m.pop("tool_version", None) if "tool_version" in ignore else None
                for p in ignore:
                    drop(m, p)
            walk(ma, mb, "", out)
        elif pa != pb:
            first = next((i for i, (x, y) in enumerate(zip(pa, pb)) if x != y), min(len(pa), len(pb)))
            out.append(f"{name}: payloads differ ({len(pa)} and {len(pb)} bytes, first at byte {first})")
        elif ea["flags"] != eb["flags"]:
            out.append(f"{name}: flags {ea['flags']} != {eb['flags']}")
    for line in out:
        print(line)
    print(f"{len(out)} difference(s) between {files[0]} and {files[1]}", file=sys.stderr)
    return 1 if out else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
