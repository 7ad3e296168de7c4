"""Check a browser's screenshot of a report page: it decodes, is not blank (many colours, a fair
share of pixels that are not the background), and every image the page names exists.

    python3 scripts/check_screenshot.py SHOT.png REPORT/index.html
"""

import pathlib
import re
import struct
import sys
import zlib


def decode_png(path):
    """Width, height and rows of RGB(A) bytes of an 8-bit, non-interlaced PNG."""
    data = pathlib.Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    pos, idat, header = 8, b"", None
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos : pos + 8])
        chunk = data[pos + 8 : pos + 8 + length]
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", chunk)
        elif kind == b"IDAT":
            idat += chunk
        pos += 12 + length
    width, height, depth, colour, _, _, interlace = header
    assert depth == 8 and interlace == 0 and colour in (2, 6), f"unexpected PNG kind {header}"
    channels = 3 if colour == 2 else 4
    raw = zlib.decompress(idat)
    stride = width * channels
    rows, prev = [], bytearray(stride)
    for y in range(height):
        kind, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1 : (y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - channels] if i >= channels else 0
            b = prev[i]
            c = prev[i - channels] if i >= channels else 0
            if kind == 1:
                line[i] = (line[i] + a) & 255
            elif kind == 2:
                line[i] = (line[i] + b) & 255
            elif kind == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif kind == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        prev = line
    return width, height, channels, rows


def main():
    shot, page = sys.argv[1], pathlib.Path(sys.argv[2])
    width, height, channels, rows = decode_png(shot)
    pixels = [row[i : i + 3] for row in rows[::4] for i in range(0, len(row), channels * 4)]
    colours = len(set(pixels))
    background = max(set(pixels), key=pixels.count)
    share = sum(p != background for p in pixels) / len(pixels)
    print(f"screenshot {width}x{height}: {colours} colours, {share:.1%} of pixels not the background")
    assert colours > 50, "the screenshot is nearly one colour: the page did not render"
    assert share > 0.05, "the screenshot is nearly all background: the page did not render"
    html = page.read_text()
    images = re.findall(r'src="([^"]+)"', html)
    missing = [i for i in images if not (page.parent / i).is_file()]
    assert images and not missing, f"the page names images that are not there: {missing}"
    print(f"{len(images)} images named by the page, all present")


if __name__ == "__main__":
    main()
