#!/usr/bin/env python3
"""Independent reader of .ivga 1.x files, written from format-spec/ivga.md.

It shares no code with the Rust implementation: only the spec. Section
numbers in comments refer to the spec. Needs numpy and zstandard
(tools/setup/python.sh installs them).

    python3 tools/ivga_read.py ASSET            # summary
    python3 tools/ivga_read.py --json ASSET     # everything, as JSON

Exit status: 0 if the file is sound, 1 with a message on the first fault.
"""

import json
import struct
import sys

import numpy as np
import zstandard

MAGIC = bytes([0x89, 0x49, 0x56, 0x47, 0x41, 0x0D, 0x0A, 0x1A])  # section 4
SUPPORTED_MAJOR, SUPPORTED_MINOR = 1, 3
REQUIRED = 1  # section 5, flag bit 0
KNOWN_TYPES = {b"META", b"MESH", b"MSHC", b"TILE", b"TILC", b"GRD3", b"GRD2", b"PREV"}
DIRECTIONS = 6
MAX_CHUNK_RAW = 1 << 32  # this reader's limit (section 1 allows one)
MAX_WINDOW = 1 << 31  # largest zstd window this reader decodes (section 9.2)
FULL_PER_VERTEX = DIRECTIONS * 3 * 3  # section 7.4


class Fault(Exception):
    pass


def _crc_table():
    # Section 6: reflected Castagnoli polynomial.
    table = []
    for i in range(256):
        c = i
        for _ in range(8):
            c = (c >> 1) ^ 0x82F63B78 if c & 1 else c >> 1
        table.append(c)
    return table


_TABLE = _crc_table()


def crc32c(data):
    crc = 0xFFFFFFFF
    t = _TABLE
    for b in data:
        crc = (crc >> 8) ^ t[(crc ^ b) & 0xFF]
    return crc ^ 0xFFFFFFFF


assert crc32c(b"123456789") == 0xE3069283


def read_header(f, file_len):
    """Section 4 and 9.1 step 1."""
    if file_len < 64:
        raise Fault(f"file of {file_len} bytes is shorter than the 64-byte header")
    f.seek(0)
    h = f.read(64)
    if h[0:8] != MAGIC:
        raise Fault(f"byte 0: bad magic {h[0:8].hex()}")
    major, minor, flags, file_length, toc_offset, chunk_count, toc_crc = struct.unpack_from("<HHIQQII", h, 8)
    if major != SUPPORTED_MAJOR:
        raise Fault(f"version {major}.{minor}: this reader reads {SUPPORTED_MAJOR}.x")
    header_crc = struct.unpack_from("<I", h, 60)[0]
    if crc32c(h[0:60]) != header_crc:
        raise Fault("header: CRC-32C mismatch")
    if flags != 0:
        raise Fault(f"byte 12: reserved header flags 0x{flags:x}")
    if any(h[40:60]):
        raise Fault("bytes 40..60: reserved header bytes not zero")
    if file_length != file_len:
        raise Fault(f"header says {file_length} bytes, file has {file_len}")
    if toc_offset < 64 or toc_offset + 40 * chunk_count != file_length:
        raise Fault("table of contents does not end the file")
    return dict(version_major=major, version_minor=minor, file_length=file_length,
                toc_offset=toc_offset, chunk_count=chunk_count, toc_crc32c=toc_crc)


def read_toc(f, hdr):
    """Section 5 and 9.1 step 2."""
    f.seek(hdr["toc_offset"])
    raw = f.read(40 * hdr["chunk_count"])
    if crc32c(raw) != hdr["toc_crc32c"]:
        raise Fault("table of contents: CRC-32C mismatch")
    toc = []
    for i in range(hdr["chunk_count"]):
        kind, flags, codec, _unused, ident, crc, offset, stored, rawsize = struct.unpack_from("<4sHBBIIQQQ", raw, 40 * i)
        e = dict(index=i, type=kind.decode("latin-1"), kind=kind, flags=flags, codec=codec, ident=ident,
                 crc32c=crc, offset=offset, stored_size=stored, raw_size=rawsize)
        if flags & ~REQUIRED:
            raise Fault(f"chunk {i}: reserved flag bits 0x{flags:x}")
        required = bool(flags & REQUIRED)
        if required and (kind not in KNOWN_TYPES or codec not in (0, 1)):
            raise Fault(f"chunk {i}: required chunk of unknown type {kind!r} or codec {codec}")
        if offset < 64 or offset + stored > hdr["toc_offset"]:
            raise Fault(f"chunk {i}: bytes {offset}..{offset + stored} outside the chunk area")
        if codec == 0 and stored != rawsize:
            raise Fault(f"chunk {i}: raw codec with stored {stored} != raw {rawsize}")
        toc.append(e)
    spans = sorted((e["offset"], e["offset"] + e["stored_size"], e["index"]) for e in toc if e["stored_size"] > 0)
    for a, b in zip(spans, spans[1:]):
        if a[1] > b[0]:
            raise Fault(f"chunks {a[2]} and {b[2]} overlap")
    seen = set()
    for e in toc:
        if e["kind"] not in KNOWN_TYPES:
            continue
        # MESH and MSHC are one kind: an asset has at most one mesh (7.8).
        kind = {b"MSHC": b"MESH", b"TILC": b"TILE"}.get(e["kind"], e["kind"])
        key = (kind, 0 if kind in (b"META", b"MESH", b"PREV") else e["ident"])
        if key in seen:
            raise Fault(f"chunk {e['index']}: duplicate {e['type']} {e['ident']}")
        seen.add(key)
    if (b"META", 0) not in seen:
        raise Fault("no META chunk")
    return toc


def payload(f, e):
    """Section 6 and 9.2."""
    f.seek(e["offset"])
    stored = f.read(e["stored_size"])
    if crc32c(stored) != e["crc32c"]:
        raise Fault(f"chunk {e['index']} ({e['type']}): CRC-32C mismatch")
    if e["codec"] == 0:
        return stored
    if e["codec"] != 1:
        raise Fault(f"chunk {e['index']}: unknown codec {e['codec']}")
    # Section 6: one Zstandard frame; a skippable frame is not one.
    if stored[:4] != b"\x28\xb5\x2f\xfd":
        raise Fault(f"chunk {e['index']}: stored bytes are not a zstd frame")
    params = zstandard.get_frame_parameters(stored)
    # Section 9.2: windows up to this reader's limit decode; beyond it is a
    # limit of the reader, not damage.
    if params.window_size > MAX_WINDOW:
        raise Fault(f"chunk {e['index']}: zstd window {params.window_size} above this reader's limit {MAX_WINDOW}")
    if params.content_size not in (zstandard.CONTENTSIZE_UNKNOWN, e["raw_size"]):
        raise Fault(f"chunk {e['index']}: frame content size {params.content_size} != {e['raw_size']}")
    if e["raw_size"] > MAX_CHUNK_RAW:
        raise Fault(f"chunk {e['index']}: raw size {e['raw_size']} above this reader's limit {MAX_CHUNK_RAW}")
    # Section 9.2: bounded. The stream reader stops at the end of the first
    # frame and we ask for one byte more than declared, so a lying frame
    # costs at most raw_size + 1 bytes.
    out = zstandard.ZstdDecompressor(max_window_size=MAX_WINDOW).stream_reader(stored).read(e["raw_size"] + 1)
    if len(out) == e["raw_size"]:
        # Now known to decode to raw_size bytes: safe to decode again to
        # learn whether anything follows the frame.
        d = zstandard.ZstdDecompressor(max_window_size=MAX_WINDOW).decompressobj()
        d.decompress(stored)
        if d.unused_data:
            raise Fault(f"chunk {e['index']}: bytes after the zstd frame")
    if len(out) != e["raw_size"]:
        raise Fault(f"chunk {e['index']}: decoded {len(out)} bytes, TOC says {e['raw_size']}")
    return out


def need_len(e, p, n):
    if len(p) != n:
        raise Fault(f"chunk {e['index']} ({e['type']}): payload of {len(p)} bytes, its counts need {n}")


def finite(e, a):
    if not np.all(np.isfinite(a)):
        raise Fault(f"chunk {e['index']} ({e['type']}): non-finite value")
    return a


def decode_meta(e, p):
    """Section 7.1: one JSON object, UTF-8 without a BOM, with the required
    members."""
    if p.startswith(b"\xef\xbb\xbf"):
        raise Fault(f"chunk {e['index']} (META): starts with a byte-order mark")
    try:
        m = json.loads(p.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as x:
        raise Fault(f"chunk {e['index']} (META): not UTF-8 JSON: {x}")
    if not isinstance(m, dict):
        raise Fault(f"chunk {e['index']} (META): not a JSON object")
    for k in ("tool_version", "units", "origin", "bounds"):
        if k not in m:
            raise Fault(f"chunk {e['index']} (META): required member {k!r} missing")
    return m


def decode_mesh(e, p):
    """Section 7.2."""
    if len(p) < 16:
        raise Fault("mesh header truncated")
    v, t, flags, reserved = struct.unpack_from("<IIII", p, 0)
    if flags & ~1 or reserved:
        raise Fault("mesh: reserved bits set")
    colours = bool(flags & 1)
    need_len(e, p, 16 + 24 * v + (4 * v if colours else 0) + 20 * t)
    at = 16
    pos = finite(e, np.frombuffer(p, "<f4", 3 * v, at).reshape(v, 3)); at += 12 * v
    nrm = finite(e, np.frombuffer(p, "<f4", 3 * v, at).reshape(v, 3)); at += 12 * v
    col = None
    if colours:
        col = np.frombuffer(p, "u1", 4 * v, at).reshape(v, 4); at += 4 * v
    idx = np.frombuffer(p, "<u4", 3 * t, at).reshape(t, 3); at += 12 * t
    if t and idx.max() >= v:
        raise Fault("mesh: vertex index out of range")
    tiles = np.frombuffer(p, "<u4", 2 * t, at).reshape(t, 2)
    return dict(positions=pos, normals=nrm, colours=col, indices=idx, tiles=tiles)


MAX_DECODED = 1 << 32  # this reader's cap on a compact mesh's decoded size (7.8)


def _fault(e, msg):
    return Fault(f"chunk {e['index']} ({e['type']}): {msg}")


def meshopt_vertex_decode(e, data, count, size):
    """meshoptimizer vertex codec, bitstream version 0, as the glTF extension
    EXT_meshopt_compression specifies it (section 7.8 cites it): header 0xa0,
    blocks of at most min(256, (8192 // size) & ~15) vertices, each byte of the
    vertex coded on its own as groups of 16 bytes of 0, 2, 4 or 8 bits (a
    2-bit header per group, all-ones values escaping to a literal byte), the
    bytes being zigzag deltas from the previous vertex; the tail holds the
    first vertex's predecessor, padded to 32 bytes."""
    if len(data) < 1 or data[0] != 0xA0:
        raise _fault(e, "vertex stream is not meshoptimizer vertex codec version 0")
    tail = max(size, 32)
    if len(data) - 1 < tail:
        raise _fault(e, "vertex stream shorter than its tail")
    last = bytearray(data[len(data) - size:])
    end = len(data) - tail
    block = min(256, (8192 // size) & ~15)
    out = np.zeros((count, size), np.uint8)
    pos = 1
    bits_of = (0, 2, 4, 8)
    for start in range(0, count, block):
        n = min(block, count - start)
        aligned = (n + 15) & ~15
        for k in range(size):
            groups = aligned // 16
            hsize = (groups + 3) // 4
            if len(data) - pos < hsize:
                raise _fault(e, "vertex stream truncated")
            header = data[pos:pos + hsize]
            pos += hsize
            vals = bytearray(aligned)
            for g in range(groups):
                if len(data) - pos < 24:  # the decoder's read limit per group
                    raise _fault(e, "vertex stream truncated")
                bits = bits_of[(header[g // 4] >> ((g % 4) * 2)) & 3]
                if bits == 0:
                    continue
                if bits == 8:
                    vals[16 * g:16 * g + 16] = data[pos:pos + 16]
                    pos += 16
                    continue
                nbytes = 2 * bits  # 16 values of `bits` bits
                packed = data[pos:pos + nbytes]
                var = pos + nbytes
                for i in range(16):
                    b = packed[(i * bits) // 8]
                    v = (b >> (8 - bits - (i * bits) % 8)) & ((1 << bits) - 1)
                    if v == (1 << bits) - 1:
                        v = data[var]
                        var += 1
                    vals[16 * g + i] = v
                pos = var
            d = np.frombuffer(bytes(vals[:n]), np.uint8).astype(np.int64)
            delta = (d >> 1) ^ -(d & 1)  # unzigzag
            col = (int(last[k]) + np.cumsum(delta)) & 0xFF
            out[start:start + n, k] = col
            last[k] = int(col[-1]) if n else last[k]
    if pos != end:
        raise _fault(e, "vertex stream has bytes left over")
    return out


def meshopt_index_decode(e, data, tri_count):
    """meshoptimizer index codec, bitstream version 1 (header 0xe1), as
    EXT_meshopt_compression specifies it: one code byte a triangle, then the
    data bytes, then the 16-byte auxiliary table; an edge FIFO and a vertex
    FIFO of 16 entries each; free indices as zigzag varint deltas."""
    M = 0xFFFFFFFF
    if len(data) < 1 + tri_count + 16:
        raise _fault(e, "index stream shorter than one byte a triangle")
    if data[0] != 0xE1:
        raise _fault(e, "index stream is not meshoptimizer index codec version 1")
    edges = [[M, M] for _ in range(16)]
    verts = [M] * 16
    eo = vo = 0
    nxt = last = 0
    code = 1
    pos = 1 + tri_count
    safe_end = len(data) - 16
    aux = data[safe_end:]
    out = np.zeros((tri_count, 3), np.uint32)

    def vbyte():
        nonlocal pos
        if pos >= len(data):
            raise _fault(e, "index stream truncated")
        lead = data[pos]; pos += 1
        if lead < 128:
            v = lead
        else:
            v = lead & 127
            shift = 7
            for _ in range(4):
                if pos >= len(data):
                    raise _fault(e, "index stream truncated")
                g = data[pos]; pos += 1
                v |= (g & 127) << shift
                shift += 7
                if g < 128:
                    break
        v &= M
        return (v >> 1) ^ (-(v & 1) & M)

    for t in range(tri_count):
        ct = data[code + t]
        if ct < 0xF0:
            fe = ct >> 4
            a, b = edges[(eo - 1 - fe) & 15]
            fec = ct & 15
            if fec < 13:
                c = nxt if fec == 0 else verts[(vo - 1 - fec) & 15]
                verts[vo] = c
                if fec == 0:
                    nxt = (nxt + 1) & M
                    vo = (vo + 1) & 15
            else:
                if pos > safe_end:
                    raise _fault(e, "index stream truncated")
                if fec != 15:
                    c = (last + fec * 2 - 27) & M
                else:
                    c = (last + vbyte()) & M
                last = c
                verts[vo] = c; vo = (vo + 1) & 15
            edges[eo] = [c, b]; eo = (eo + 1) & 15
            edges[eo] = [a, c]; eo = (eo + 1) & 15
        else:
            if ct < 0xFE:
                ca = aux[ct & 15]
            else:
                if pos > safe_end:
                    raise _fault(e, "index stream truncated")
                ca = data[pos]; pos += 1
            feb, fec = ca >> 4, ca & 15
            if ct < 0xFE:
                a = nxt; nxt = (nxt + 1) & M
                b = nxt if feb == 0 else verts[(vo - feb) & 15]
                if feb == 0:
                    nxt = (nxt + 1) & M
                c = nxt if fec == 0 else verts[(vo - fec) & 15]
                if fec == 0:
                    nxt = (nxt + 1) & M
                pb, pc = feb == 0, fec == 0
            else:
                fea = 0 if ct == 0xFE else 15
                if ca == 0:
                    nxt = 0
                a = 0
                if fea == 0:
                    a = nxt; nxt = (nxt + 1) & M
                if feb == 0:
                    b = nxt; nxt = (nxt + 1) & M
                else:
                    b = verts[(vo - feb) & 15]
                if fec == 0:
                    c = nxt; nxt = (nxt + 1) & M
                else:
                    c = verts[(vo - fec) & 15]
                if fea == 15:
                    last = a = (last + vbyte()) & M
                if feb == 15:
                    last = b = (last + vbyte()) & M
                if fec == 15:
                    last = c = (last + vbyte()) & M
                pb, pc = feb in (0, 15), fec in (0, 15)
            out[t] = (a, b, c)
            verts[vo] = a; vo = (vo + 1) & 15
            verts[vo] = b; vo = (vo + int(pb)) & 15
            verts[vo] = c; vo = (vo + int(pc)) & 15
            edges[eo] = [b, a]; eo = (eo + 1) & 15
            edges[eo] = [c, b]; eo = (eo + 1) & 15
            edges[eo] = [a, c]; eo = (eo + 1) & 15
            continue
        out[t] = (a, b, c)
    if pos != safe_end:
        raise _fault(e, "index stream has bytes left over")
    return out


def decode_mshc(e, p):
    """Section 7.8, the compact mesh."""
    if len(p) < 48:
        raise _fault(e, "compact mesh header truncated")
    v, t, flags, reserved = struct.unpack_from("<IIII", p, 0)
    mn = np.frombuffer(p, "<f4", 3, 16).astype(np.float32)
    step = np.float32(struct.unpack_from("<f", p, 28)[0])
    lens = struct.unpack_from("<IIII", p, 32)
    if flags & ~3 or reserved:
        raise _fault(e, "reserved bits set")
    if not (np.all(np.isfinite(mn)) and np.isfinite(step) and step > 0):
        raise _fault(e, "grid minimum or step not finite and positive")
    colours = bool(flags & 1)
    if not colours and lens[1]:
        raise _fault(e, "colour stream without colours")
    need_len(e, p, 48 + sum(lens))
    if v * (16 + 28 + (8 if colours else 0)) + t * 32 > MAX_DECODED:
        raise _fault(e, "decoded size beyond this reader's limit")
    at = [48]
    for n in lens:
        at.append(at[-1] + n)
    streams = [p[at[i]:at[i + 1]] for i in range(4)]
    rec = meshopt_vertex_decode(e, streams[0], v, 16).view("<u4").reshape(v, 4)
    col = meshopt_vertex_decode(e, streams[1], v, 4) if colours else None
    tri = meshopt_index_decode(e, streams[2], t)
    q = rec[:, :3].astype(np.float32)
    pos = finite(e, (mn[None, :] + q * step).astype(np.float32))
    nq = np.stack([rec[:, 3] & 0xFFFF, rec[:, 3] >> 16], axis=-1)
    nrm = oct_decode(nq).astype(np.float32)
    ts = streams[3]
    i = 0

    def varint():
        nonlocal i
        x = 0
        for k in range(5):
            if i >= len(ts):
                raise _fault(e, "tile stream truncated")
            b = ts[i]; i += 1
            x |= (b & 127) << (7 * k)
            if b < 128:
                return x
        raise _fault(e, "tile stream varint longer than 5 bytes")

    def unzig(z):
        return (z >> 1) ^ -(z & 1)

    implied = bool(flags & 2)
    tiles = np.zeros((t, 2), np.uint32)
    idx = np.zeros((t, 3), np.uint32)
    counters = {}
    page = slot = 0
    for k in range(t):
        x = varint()
        r = x % 3
        page += unzig(x // 3)
        if implied:
            if page == 0xFFFFFFFF:
                slot = 0xFFFFFFFF
            else:
                slot = counters.get(page, 0)
                counters[page] = slot + 1
        else:
            slot += unzig(varint())
        if not (0 <= page <= 0xFFFFFFFF and 0 <= slot <= 0xFFFFFFFF):
            raise _fault(e, f"triangle {k}: page or slot outside 0..2^32")
        tiles[k] = (page, slot)
        d = tri[k]
        idx[k] = (d[r], d[(r + 1) % 3], d[(r + 2) % 3])
    if i != len(ts):
        raise _fault(e, "tile stream has bytes left over")
    if t and idx.max() >= v:
        raise _fault(e, "vertex index out of range")
    return dict(positions=pos, normals=nrm, colours=col, indices=idx, tiles=tiles)


def oct_decode(q):
    """Section 7.3, OCT16."""
    p = q.astype(np.float32) / np.float32(65535.0) * np.float32(2.0) - np.float32(1.0)
    px, py = p[..., 0], p[..., 1]
    z = np.float32(1.0) - np.abs(px) - np.abs(py)
    sx = np.where(px >= 0, np.float32(1.0), np.float32(-1.0))
    sy = np.where(py >= 0, np.float32(1.0), np.float32(-1.0))
    x = np.where(z < 0, (np.float32(1.0) - np.abs(py)) * sx, px)
    y = np.where(z < 0, (np.float32(1.0) - np.abs(px)) * sy, py)
    v = np.stack([x, y, z], axis=-1)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def decode_tile(e, p):
    """Section 7.3."""
    if len(p) < 16:
        raise Fault("tile header truncated")
    page, r, fmt, n, reserved = struct.unpack_from("<IHHII", p, 0)
    if page != e["ident"] or r == 0 or fmt != 1 or reserved:
        raise Fault(f"tile page {e['ident']}: bad header")
    need_len(e, p, 16 + 4 * n * r * r)
    texels = np.frombuffer(p, "<u2", 2 * n * r * r, 16).reshape(n, r, r, 2)
    return dict(page=page, resolution=r, tile_count=n, texels=texels)


TILC_CODECS = {1: "oct16", 2: "oct8", 3: "local16", 4: "local8", 5: "bc5"}


def tilc_levels(r):
    """Section 7.9: R_0 = R, R_(l+1) = ceil(R_l / 2), down to 1."""
    out = [r]
    while out[-1] > 1:
        out.append((out[-1] + 1) // 2)
    return out


def tilc_grid(n):
    """Section 7.9: cols = ceil(sqrt(N)) exactly, rows = ceil(N / cols)."""
    if n == 0:
        return 0, 0
    c = 1
    while c * c < n:
        c += 1
    return c, -(-n // c)


def tilc_level_bytes(codec, r, n):
    if codec in (1, 3):
        return 4 * n * r * r
    if codec in (2, 4):
        return 2 * n * r * r
    cols, rows = tilc_grid(n)
    b = -(-r // 4)
    return 16 * cols * b * rows * b


def decode_tilc(e, p):
    """Section 7.9: the header and each level's bytes (decoded later, with the mesh)."""
    if len(p) < 16:
        raise Fault("compact tile header truncated")
    page, r, codec, levels, n, reserved = struct.unpack_from("<IHBBII", p, 0)
    if page != e["ident"] or r == 0 or codec not in TILC_CODECS or reserved:
        raise Fault(f"compact tile page {e['ident']}: bad header")
    sizes = tilc_levels(r)
    if not 1 <= levels <= len(sizes):
        raise Fault(f"compact tile page {page}: {levels} levels for R {r}")
    lens = [tilc_level_bytes(codec, sizes[l], n) for l in range(levels)]
    need_len(e, p, 16 + sum(lens))
    at, raw = 16, {}
    for l in reversed(range(levels)):  # coarsest first
        raw[l] = p[at : at + lens[l]]
        at += lens[l]
    return dict(page=page, resolution=r, tile_count=n, codec=TILC_CODECS[codec], levels=levels, raw=raw)


def _unorm8(q):
    return q.astype(np.float64) / 255.0 * 2.0 - 1.0


def _zigzag_back(z, centre):
    z = z.astype(np.int64)
    return np.where(z % 2 == 0, z // 2, -(z + 1) // 2) + centre


def _oct_decode_any(px, py):
    """The octahedral map of section 7.3 from p in [-1, 1], in float64."""
    z = 1.0 - np.abs(px) - np.abs(py)
    sx = np.where(px >= 0, 1.0, -1.0)
    sy = np.where(py >= 0, 1.0, -1.0)
    x = np.where(z < 0, (1.0 - np.abs(py)) * sx, px)
    y = np.where(z < 0, (1.0 - np.abs(px)) * sy, py)
    v = np.stack([x, y, z], axis=-1)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _normalize_or(v, fallback):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    ok = n > 1e-20
    return np.where(ok, v / np.where(ok, n, 1.0), fallback)


def tilc_frames(mesh, page, n, r):
    """Section 7.9, the local frame: [T, B, N] per texel centre, shape (n, r, r, 3, 3)."""
    tri = np.full(n, -1, np.int64)
    if mesh is not None:
        for t, (pg, slot) in enumerate(mesh["tiles"].tolist()):
            if pg == page and slot < n and tri[slot] < 0:
                tri[slot] = t
    nrm = np.tile(np.array([0.0, 0.0, 1.0]), (n, 3, 1))
    edge = np.tile(np.array([1.0, 0.0, 0.0]), (n, 1))
    face = np.tile(np.array([0.0, 0.0, 1.0]), (n, 1))
    has = tri >= 0
    if has.any():
        idx = mesh["indices"].reshape(-1, 3)[tri[has]]
        pos = mesh["positions"].astype(np.float64)[idx]
        nrm[has] = mesh["normals"].astype(np.float64)[idx]
        edge[has] = pos[:, 1] - pos[:, 0]
        face[has] = _normalize_or(np.cross(pos[:, 1] - pos[:, 0], pos[:, 2] - pos[:, 0]), np.array([0.0, 0.0, 1.0]))
    c = (np.arange(r) + 0.5) / r
    u = c[None, None, :, None]  # s along columns
    v = c[None, :, None, None]  # t along rows
    n0, n1, n2 = (nrm[:, k][:, None, None, :] for k in range(3))
    nn = _normalize_or(n0 + u * (n1 - n0) + v * (n2 - n0), face[:, None, None, :])
    e = edge[:, None, None, :]
    t = e - np.sum(e * nn, axis=-1, keepdims=True) * nn
    # Where e is along N any orthonormal vector will do (section 7.9); +X or +Y off N.
    alt = np.where(np.abs(nn[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    alt = alt - np.sum(alt * nn, axis=-1, keepdims=True) * nn
    t = _normalize_or(t, _normalize_or(alt, np.array([1.0, 0.0, 0.0])))
    b = np.cross(nn, t)
    return t, b, nn


def bc4_decode(block):
    """One BC4 channel block (8 bytes) to 16 unorm8 values, row-major."""
    r0, r1 = int(block[0]), int(block[1])
    if r0 > r1:
        pal = [r0, r1] + [((7 - i) * r0 + i * r1) / 7.0 for i in range(1, 7)]
    else:
        pal = [r0, r1] + [((5 - i) * r0 + i * r1) / 5.0 for i in range(1, 5)] + [0, 255]
    bits = int.from_bytes(bytes(block[2:8]), "little")
    return np.array([pal[(bits >> (3 * i)) & 7] for i in range(16)], np.float64)


def decode_tilc_level(tp, mesh, level):
    """Section 7.9: level `level` of a compact page as unit normals, shape (n, r, r, 3)."""
    n, codec = tp["tile_count"], tp["codec"]
    r = tilc_levels(tp["resolution"])[level]
    raw = tp["raw"][level]
    m = n * r * r
    if codec == "oct16":
        q = np.frombuffer(raw, "<u2").reshape(n, r, r, 2)
        return oct_decode(q).astype(np.float64)
    if codec == "oct8":
        q = np.frombuffer(raw, "u1").reshape(n, r, r, 2)
        return _oct_decode_any(_unorm8(q[..., 0]), _unorm8(q[..., 1]))
    t, b, nn = tilc_frames(mesh, tp["page"], n, r)
    if codec == "local16":
        a = np.frombuffer(raw, "u1").astype(np.int64)
        hi, lo = a[: 2 * m].reshape(2, n, r, r), a[2 * m :].reshape(2, n, r, r)
        q = _zigzag_back(hi * 256 + lo, 32768)
        loc = _oct_decode_any(q[0] / 65535.0 * 2.0 - 1.0, q[1] / 65535.0 * 2.0 - 1.0)
    elif codec == "local8":
        q = _zigzag_back(np.frombuffer(raw, "u1").reshape(2, n, r, r), 128)
        loc = _oct_decode_any(q[0] / 255.0 * 2.0 - 1.0, q[1] / 255.0 * 2.0 - 1.0)
    else:
        cols, rows = tilc_grid(n)
        cell = 4 * (-(-r // 4))
        w, h = cols * cell, rows * cell
        img = np.zeros((h, w, 2))
        blocks = np.frombuffer(raw, "u1").reshape(h // 4, w // 4, 16)
        for by in range(h // 4):
            for bx in range(w // 4):
                for c in range(2):
                    img[4 * by : 4 * by + 4, 4 * bx : 4 * bx + 4, c] = bc4_decode(blocks[by, bx, 8 * c : 8 * c + 8]).reshape(4, 4)
        xy = np.zeros((n, r, r, 2))
        for k in range(n):
            ox, oy = (k % cols) * cell, (k // cols) * cell
            xy[k] = img[oy : oy + r, ox : ox + r]
        x, y = xy[..., 0] / 255.0 * 2.0 - 1.0, xy[..., 1] / 255.0 * 2.0 - 1.0
        z = np.sqrt(np.maximum(0.0, 1.0 - x * x - y * y))
        loc = np.stack([x, y, z], axis=-1)
    out = loc[..., :1] * t + loc[..., 1:2] * b + loc[..., 2:3] * nn
    return _normalize_or(out, nn)


def decode_body(e, p, at, n, forms):
    """Section 7.4."""
    if forms & ~7 or forms == 0 or forms & 3 == 3:
        raise Fault(f"chunk {e['index']}: bad forms 0x{forms:x}")
    size = (n + 7) // 8 + (108 * n if forms & 1 else 0) + (216 * n if forms & 2 else 0) + (60 * n if forms & 4 else 0)
    need_len(e, p, at + size)
    vb = np.frombuffer(p, "u1", (n + 7) // 8, at)
    valid = np.unpackbits(vb, bitorder="little")
    if valid[n:].any():
        raise Fault("grid validity padding bits set")
    out = dict(forms=forms, valid=valid[:n].astype(bool))
    at += (n + 7) // 8
    if forms & 1:
        out["full"] = finite(e, np.frombuffer(p, "<f2", FULL_PER_VERTEX * n, at).astype(np.float32))
        out["precision"] = "f16"
        at += 108 * n
    elif forms & 2:
        out["full"] = finite(e, np.frombuffer(p, "<f4", FULL_PER_VERTEX * n, at))
        out["precision"] = "f32"
        at += 216 * n
    if forms & 4:
        rec = np.dtype([("colour", "<f2", 3), ("direction", "<u2", 2)])
        c = np.frombuffer(p, rec, 6 * n, at)
        out["compact_colour"] = finite(e, c["colour"].astype(np.float32)).reshape(n * 6, 3)
        out["compact_direction"] = c["direction"].reshape(n * 6, 2)
    return out


def decode_grid3(e, p):
    """Section 7.5."""
    if len(p) < 48:
        raise Fault("GRD3 header truncated")
    gid, nx, ny, nz, forms, reserved = struct.unpack_from("<IIIIII", p, 0)
    if gid != e["ident"] or reserved:
        raise Fault("GRD3: bad id or reserved field")
    origin = finite(e, np.frombuffer(p, "<f4", 3, 24))
    spacing = finite(e, np.frombuffer(p, "<f4", 3, 36))
    g = dict(id=gid, dims=[nx, ny, nz], origin=origin, spacing=spacing)
    g.update(decode_body(e, p, 48, nx * ny * nz, forms))
    return g


def decode_grid2(e, p):
    """Section 7.6."""
    if len(p) < 72:
        raise Fault("GRD2 header truncated")
    gid, nu, nv, forms = struct.unpack_from("<IIII", p, 0)
    if gid != e["ident"]:
        raise Fault("GRD2: bad id")
    frame = finite(e, np.frombuffer(p, "<f4", 14, 16))
    g = dict(id=gid, dims=[nu, nv], origin=frame[0:3], axis_u=frame[3:6], axis_v=frame[6:9],
             normal=frame[9:12], spacing=frame[12:14])
    g.update(decode_body(e, p, 72, nu * nv, forms))
    return g


def read(path):
    with open(path, "rb") as f:
        f.seek(0, 2)
        hdr = read_header(f, f.tell())
        toc = read_toc(f, hdr)
        asset = dict(header=hdr, toc=toc, mesh=None, tiles={}, grids3={}, grids2={}, preview=None, skipped=[])
        for e in toc:
            k = e["kind"]
            if k not in KNOWN_TYPES or e["codec"] not in (0, 1):
                asset["skipped"].append(e["index"])  # section 8: optional, unknown type or codec
                continue
            p = payload(f, e)
            if k == b"META":
                asset["metadata"] = decode_meta(e, p)
            elif k == b"MESH":
                asset["mesh"] = decode_mesh(e, p)
            elif k == b"MSHC":
                asset["mesh"] = decode_mshc(e, p)
            elif k == b"TILE":
                asset["tiles"][e["ident"]] = decode_tile(e, p)
            elif k == b"TILC":
                asset["tiles"][e["ident"]] = decode_tilc(e, p)
            elif k == b"GRD3":
                asset["grids3"][e["ident"]] = decode_grid3(e, p)
            elif k == b"GRD2":
                asset["grids2"][e["ident"]] = decode_grid2(e, p)
            elif k == b"PREV":
                if p[:8] != b"\x89PNG\r\n\x1a\n":
                    raise Fault("preview is not a PNG")
                asset["preview"] = len(p)
        m = asset["mesh"]
        if m is not None:
            for t, (page, slot) in enumerate(m["tiles"].tolist()):
                if page == 0xFFFFFFFF and slot == 0xFFFFFFFF:
                    continue
                tp = asset["tiles"].get(page)
                if tp is None or slot >= tp["tile_count"]:
                    raise Fault(f"triangle {t}: tile address page {page} slot {slot} names no tile")
        return asset


def to_json(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, bytes):
        return x.decode("latin-1")
    if isinstance(x, dict):
        return {str(k): to_json(v) for k, v in x.items()}
    if isinstance(x, list):
        return [to_json(v) for v in x]
    return x


def main(argv):
    args = [a for a in argv if not a.startswith("--")]
    if len(args) != 1:
        print(__doc__, file=sys.stderr)
        return 2
    try:
        asset = read(args[0])
    except Fault as e:
        print(f"ivga_read: {args[0]}: {e}", file=sys.stderr)
        return 1
    if "--json" in argv:
        for t in asset["tiles"].values():
            if "raw" in t:  # TILC: level 0 against the mesh's frames
                t["normals"] = decode_tilc_level(t, asset["mesh"], 0)
                t["raw"] = {}
            else:
                t["normals"] = oct_decode(t["texels"])
        json.dump(to_json(asset), sys.stdout)
    else:
        h = asset["header"]
        print(f"{args[0]}: .ivga {h['version_major']}.{h['version_minor']}, {h['file_length']} bytes, {h['chunk_count']} chunks")
        for e in asset["toc"]:
            print(f"  {e['index']:3} {e['type']} {e['ident']:6} codec {e['codec']} stored {e['stored_size']:10} raw {e['raw_size']:10}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
