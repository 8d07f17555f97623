#!/usr/bin/python3
"""Writes the hostile-input corpus of issue #15.

    make_hostile.py small DIR   the small files, as committed in tests/data/hostile/{frames,configs}
    make_hostile.py large DIR   the large ones (PNG bomb, huge configs), generated at test time
    make_hostile.py special DIR FIFOs, symlink loops, device links (cannot live in git)

Frames are named so that lexicographic order interleaves bad files with good
ones: replay must give every bad file its own error line and go on.
"""
import os
import struct
import sys
import zlib


def png_chunk(kind, data):
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def png(width, height, rows=None, bit_depth=8, color=0, idat=None, palette=None):
    """A PNG; rows: iterable of raw scanlines (without the filter byte)."""
    out = b"\x89PNG\r\n\x1a\n" + png_chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, bit_depth, color, 0, 0, 0))
    if palette:
        out += png_chunk(b"PLTE", palette)
    if idat is None:
        z = zlib.compressobj(9)
        parts = []
        for r in rows:
            parts.append(z.compress(b"\x00" + r))
        parts.append(z.flush())
        idat = b"".join(parts)
    return out + png_chunk(b"IDAT", idat) + png_chunk(b"IEND", b"")


def png_bomb(width, height):
    """A valid all-black PNG that inflates to width*height bytes (20000^2: ~390 KB on disk, 400 MB decoded)."""
    z = zlib.compressobj(9)
    row = b"\x00" * (width + 1)
    parts = [z.compress(row) for _ in range(height)]
    parts.append(z.flush())
    return png(width, height, idat=b"".join(parts))


def disc_rows(w, h, cx, cy, r, fg=200, bg=20, channels=1, depth=8):
    """An anti-aliased bright disc (4x4 supersampled), as PNG/PNM rows."""
    rows = []
    for y in range(h):
        row = bytearray()
        for x in range(w):
            cov = 0
            for sy in range(4):
                for sx in range(4):
                    dx = x + (sx + 0.5) / 4 - 0.5 - cx
                    dy = y + (sy + 0.5) / 4 - 0.5 - cy
                    cov += dx * dx + dy * dy <= r * r
            v = round(bg + (fg - bg) * cov / 16)
            if depth == 16:
                v16 = v * 257
                row += bytes([v16 >> 8, v16 & 0xFF]) * channels
            else:
                row += bytes([v]) * channels
        rows.append(bytes(row))
    return rows


W, H = 320, 240


def small(d):
    frames = os.path.join(d, "frames")
    configs = os.path.join(d, "configs")
    os.makedirs(frames, exist_ok=True)
    os.makedirs(configs, exist_ok=True)

    def put(name, data):
        with open(os.path.join(frames, name), "wb") as f:
            f.write(data)

    good = disc_rows(W, H, 160.3, 118.7, 40)
    put("a00_good.png", png(W, H, good))
    put("a01_header_65535x65535.png", png(65535, 65535, idat=zlib.compress(b"")))
    put("a02_header_100000x100000.pgm", b"P5 100000 100000 255\n" + b"\x00" * 100)
    put("a03_good.pgm", b"P5\n# a comment\n%d %d\n255\n" % (W, H) + b"".join(good))
    put("a04_tiny_3x3.png", png(3, 3, [b"\x80\x80\x80"] * 3))
    put("a05_tiny_1x1.pgm", b"P5 1 1 255\n\x80")
    put("a06_truncated.png", png(W, H, good)[:300])
    put("a07_garbage.png", b"this is not an image at all\n" * 4)
    put("a08_empty.png", b"")
    put("a09_tiff.tif", b"II*\x00" + b"\x00" * 60)
    put("a10_jpeg.jpg", b"\xff\xd8\xff\xe0" + b"\x00" * 60)
    put("a11_maxval0.pgm", b"P5 4 4 0\n" + b"\x00" * 16)
    put("a12_ascii_over_maxval.pgm", b"P2 2 2 10\n1 2 3 99\n")
    put("a13_endless_digits.pgm", b"P5 " + b"9" * 200 + b" 4 255\n")
    put("a14_truncated.pgm", b"P5 320 240 255\n" + b"\x00" * 1000)
    put("a15_wrong_size_16x16.png", png(16, 16, [b"\x10" * 16] * 16))
    put("a16_good_rgb.ppm", b"P6 %d %d 255\n" % (W, H) + b"".join(disc_rows(W, H, 160.3, 118.7, 40, channels=3)))
    put("a17_good_16bit.png", png(W, H, disc_rows(W, H, 160.3, 118.7, 40, depth=16), bit_depth=16))
    put("a18_bad_crc.png", png(W, H, good).replace(b"IEND", b"IEN_"))
    put("a19_good_palette.png",
        png(W, H, [bytes(min(255, v // 16) for v in r) for r in good], color=3,
            palette=b"".join(bytes([i * 16] * 3) for i in range(16))))
    put("a20_header_16385x240.png", png(16385, 240, idat=zlib.compress(b"")))

    base = """calibration:
  camera_matrix: [[500, 0, 159.5], [0, 500, 119.5], [0, 0, 1]]
  image_size: [320, 240]
sphere:
  radius_mm: 10
"""
    cfgs = {
        "nonscalar_key_top.yaml": base + "? [a, b]\n: 1\n",
        "nonscalar_key_nested.yaml": base.replace("  radius_mm: 10\n", "  radius_mm: 10\n  ? {x: 1}\n  : 2\n"),
        "duplicate_radius.yaml": base.replace("  radius_mm: 10\n", "  radius_mm: 14\n  radius_mm: -3\n"),
        "duplicate_modbus.yaml": base + "modbus:\n  port: 1502\nmodbus:\n  port: 99999\n",
        "two_documents.yaml": base + "---\nsphere:\n  radius_mm: -3\n",
        "dist_1e10.yaml": base.replace("  image_size", "  dist_coeffs: [1e10, 0, 0, 0, 0]\n  image_size"),
        "dist_folds.yaml": base.replace("  image_size", "  dist_coeffs: [-1.5, 0, 0, 0, 0]\n  image_size"),
        "sim_65535.yaml": base.replace("[320, 240]", "[65535, 65535]") + "camera:\n  backend: sim\n",
        "sim_9000.yaml": base.replace("[320, 240]", "[9000, 9000]") + "camera:\n  backend: sim\n",
        "image_size_16385.yaml": base.replace("[320, 240]", "[16385, 240]") + "camera:\n  backend: v4l2\n",
        "spheres_65.yaml": base + "camera:\n  sim:\n    spheres: [" + ", ".join(["{center_mm: [0, 0, 300]}"] * 65) + "]\n",
        "alias_bomb.yaml": base + "".join(
            f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}" if i else "x"] * 9) + "]\n" for i in range(9)) + "bomb: *l8\n",
        "deep_nesting.yaml": base + "camera: " + "[" * 5000 + "]" * 5000 + "\n",
        "cyclic_alias.yaml": base + "camera: &c\n  sim: *c\n",
        "null_key.yaml": base + "~: 1\n",
    }
    for name, text in cfgs.items():
        with open(os.path.join(configs, name), "w") as f:
            f.write(text)


def large(d):
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, "bomb_20000x20000.png"), "wb") as f:
        f.write(png_bomb(20000, 20000))
    base = """calibration:
  camera_matrix: [[500, 0, 159.5], [0, 500, 119.5], [0, 0, 1]]
sphere:
  radius_mm: 10
"""
    with open(os.path.join(d, "spheres_1500000.yaml"), "w") as f:
        f.write(base + "camera:\n  sim:\n    spheres:\n")
        line = "      - {center_mm: [0, 0, 300]}\n"
        f.write(line * 1_500_000)
    with open(os.path.join(d, "string_50MB.yaml"), "w") as f:
        f.write(base + "unknown_key: '" + "x" * (50 << 20) + "'\n")
    # Below the 64 KiB file limit: the value must still be cut in the message,
    # and a long flow list must be refused by its size, not read whole.
    with open(os.path.join(d, "string_50KB.yaml"), "w") as f:
        f.write(base + "unknown_key: '" + "x" * 50_000 + "'\n")
    with open(os.path.join(d, "spheres_flow_20000.yaml"), "w") as f:
        f.write(base + "camera:\n  sim:\n    spheres: [" + ",".join(["{}"] * 20_000) + "]\n")


def special(d):
    os.makedirs(d, exist_ok=True)
    os.mkfifo(os.path.join(d, "b00_fifo.png"))
    os.symlink("b01_loop.png", os.path.join(d, "b01_loop.png"))
    os.symlink("/dev/zero", os.path.join(d, "b02_dev_zero.pgm"))
    os.symlink("does_not_exist.png", os.path.join(d, "b03_dangling.png"))
    os.mkdir(os.path.join(d, "b04_directory.png"))


if __name__ == "__main__":
    {"small": small, "large": large, "special": special}[sys.argv[1]](sys.argv[2])
