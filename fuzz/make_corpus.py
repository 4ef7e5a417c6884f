"""Write the seed corpora (small valid files of every format, made here, no
third-party data): python fuzz/make_corpus.py. Run from the repository root."""

import struct
import zlib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent / "corpus"


def put(target, name, data: bytes):
    d = ROOT / target
    d.mkdir(parents=True, exist_ok=True)
    (d / name).write_bytes(data)


def main():
    put("obj", "triangle.obj", b"# a triangle\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/1\n")
    put("obj", "quad.obj", b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\nf -1 -2 -3\n")
    put("ply", "ascii.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty float u\nproperty float v\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0 0 0\n1 0 0 1 0\n0 1 0 0 1\n3 0 1 2\n")
    body = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n"
    body += struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<B3I", 3, 0, 1, 2)
    put("ply", "binary.ply", body)
    # Mitsuba serialized v4: one triangle with normals off.
    mesh = struct.pack("<I", 0x1000) + b"m\0" + struct.pack("<QQ", 3, 1) + struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<3I", 0, 1, 2)
    blob = struct.pack("<HH", 0x041C, 4) + zlib.compress(mesh)
    put("serialized", "triangle.serialized", blob + struct.pack("<QI", 0, 1))
    # Radiance HDR, flat (not run-length encoded), 2 × 2.
    put("hdr", "flat.hdr", b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 2 +X 2\n" + bytes([128, 64, 32, 129] * 4))
    # PNG 2 × 2 RGB, written by hand (zlib + CRCs).
    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
    raw = b"".join(b"\0" + bytes([255, 0, 0, 0, 255, 0]) for _ in range(2))
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 2, 2, 8, 2, 0, 0, 0)) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")
    put("png", "rgb2x2.png", png)
    # MERL: only the header (a whole table is 35 MB); the fuzzer grows it.
    put("merl", "header.binary", struct.pack("<3i", 90, 90, 180))
    # RGL tensor container with two small fields.
    def tensor(fields):
        # Fields packed in order, 8-byte aligned, as the reader requires.
        head = b"tensor_file\0" + bytes([1, 0]) + struct.pack("<I", len(fields))
        hsize = len(head) + sum(2 + len(n) + 2 + 1 + 8 + 8 * a.ndim for n, a in fields)
        offset = (hsize + 7) // 8 * 8
        meta, data = b"", b""
        for n, a in fields:
            meta += struct.pack("<H", len(n)) + n + struct.pack("<HBQ", a.ndim, 10, offset + len(data)) + b"".join(struct.pack("<Q", s) for s in a.shape)
            data += a.astype("<f4").tobytes()
            data += b"\0" * ((-len(data)) % 8)
        return head + meta + b"\0" * (offset - hsize) + data
    put("tensor", "two_fields.bsdf", tensor([(b"theta_i", np.linspace(0, 1.5, 4)), (b"phi_i", np.zeros(1))]))
    import gonio
    from gonio.measured import write_tensor

    # A whole (tiny) RGL material: the fuzzer reaches the RGL reader's shape checks and warps.
    rng = np.random.default_rng(3)
    n, nt = 4, 3
    rgl = {
        "description": np.frombuffer(b"fuzz seed", dtype=np.uint8),
        "jacobian": np.ones(1, np.uint8),
        "theta_i": np.linspace(0, 1.4, nt).astype(np.float32),
        "phi_i": np.zeros(1, np.float32),
        "ndf": rng.uniform(0.5, 2, (n, n)).astype(np.float32),
        "sigma": rng.uniform(0.5, 2, (n, n)).astype(np.float32),
        "vndf": rng.uniform(0.5, 2, (1, nt, n, n)).astype(np.float32),
        "luminance": rng.uniform(0.5, 2, (1, nt, n, n)).astype(np.float32),
        "rgb": rng.uniform(0.1, 1, (1, nt, 3, n, n)).astype(np.float32),
    }
    d = ROOT / "tensor"
    write_tensor(d / "tiny_rgl.bsdf", rgl)
    assert gonio.load({"type": "measured", "filename": str(d / "tiny_rgl.bsdf")}) is not None
    # PLY with an element that has no properties (its items hold nothing).
    put("ply", "empty_element.ply", b"ply\nformat ascii 1.0\ncomment nothing\nelement junk 2\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")

    scene = {"type": "scene", "integrator": {"type": "direct"},
             "sensor": {"type": "perspective", "fov": 40, "film": {"type": "hdrfilm", "width": 4, "height": 4}},
             "sky": {"type": "constant"}}
    img = gonio.render(scene, spp=1)
    tmp = ROOT / "exr" / "tiny.exr"
    tmp.parent.mkdir(parents=True, exist_ok=True)
    gonio.render.write_image(img, str(tmp))
    examples = Path(__file__).resolve().parents[1] / "examples"
    for p in sorted(examples.glob("*.xml"))[:3]:
        put("xml", p.name, p.read_bytes())
    put("xml", "minimal.xml", b'<scene version="3.0.0"><default name="spp" value="4"/><bsdf type="diffuse" id="w"><rgb name="reflectance" value="0.5"/></bsdf><shape type="sphere"><ref id="w"/></shape><emitter type="constant"/></scene>')
    # gonio's own BTF format: a 2 × 2-texel table with 2 × 2 direction bins.
    from gonio import btf

    t = ROOT / "btf"
    t.mkdir(parents=True, exist_ok=True)
    btf.write(t / "tiny.gbtf", btf.Table(2, 2, 2, 2, np.full((2, 2, 4, 4, 3), 0.25, np.float32), '{"what": "fuzz seed"}'))
    print("seeds in", ROOT)


if __name__ == "__main__":
    main()
