#!/usr/bin/python3
"""Writes the real Ki-67 scan in tests/data (qupath_OS-2-ndpi.ome.tif, 2202 x 2202, JPEG in TIFF) as an RGB
PNG, the texture `scalestain synth --texture` tiles over benchmark slides: a nuclear IHC stain, DAB in a
minority of nuclei over hematoxylin, as the sparse stains Scale Stain is for look.

`synth` reads PNG, JPEG and JPEG 2000, and Pillow cannot decode this TIFF's JPEG tiles, so the scan goes
through Debian's OrthancWSIDicomizer (uncompressed, one level) and its frames are stitched with pydicom.

Usage: ki67_texture.py OUT.png
"""
import pathlib
import subprocess
import sys
import tempfile

import numpy as np
import pydicom
from PIL import Image

SCAN = pathlib.Path(__file__).resolve().parents[1] / "data" / "ihc" / "qupath_OS-2-ndpi.ome.tif"


def main() -> int:
    if len(sys.argv) != 2:
        print(__doc__.strip().splitlines()[-1], file=sys.stderr)
        return 64
    with tempfile.TemporaryDirectory() as folder:
        subprocess.run(["OrthancWSIDicomizer", "--folder", folder, "--compression", "none", "--reencode", "1",
                        "--levels", "1", "--pyramid", "1", str(SCAN)], check=True, capture_output=True)
        parts = [pydicom.dcmread(p) for p in pathlib.Path(folder).glob("*.dcm")]
    if not parts:
        print(f"OrthancWSIDicomizer wrote no instance for {SCAN}", file=sys.stderr)
        return 1
    # TILED_FULL in row-major order, split into concatenation parts: their frame offsets order them.
    parts.sort(key=lambda ds: int(getattr(ds, "ConcatenationFrameOffsetNumber", 0)))
    frames = np.concatenate([ds.pixel_array.reshape(-1, ds.Rows, ds.Columns, 3) for ds in parts])
    first = parts[0]
    width, height, tile = int(first.TotalPixelMatrixColumns), int(first.TotalPixelMatrixRows), int(first.Columns)
    across = -(-width // tile)
    canvas = np.zeros((-(-height // tile) * tile, across * tile, 3), np.uint8)
    for i, frame in enumerate(frames):
        row, column = divmod(i, across)
        canvas[row * tile:(row + 1) * tile, column * tile:(column + 1) * tile] = frame
    Image.fromarray(canvas[:height, :width]).save(sys.argv[1])
    return 0


if __name__ == "__main__":
    sys.exit(main())
