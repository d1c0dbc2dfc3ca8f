#!/usr/bin/env python3
"""The default --od-background lies past the unstained mode of real H-DAB scans, and not in the stained range.

With the default median gate (pipeline/importance_gate.hpp) it is the concentration at or above which a pixel
is kept whatever its neighbours, (0099,xx0E) in the private block: the cut-off a lone pixel must pass, as
every pixel had to before the gate; below it, down to the gate's floor, only spatially coherent stain is
kept (tests/scripts/test_importance_gate.py). Without a gate it is the concentration mapped to 0, (0099,xx05).

For each real image, the DAB concentration of every pixel is computed here in numpy (Beer-Lambert OD
projected on the DAB column of the inverse of the H-DAB rows `scalestain stains` prints) and binned at
0.01 OD. The default (the OD range a conversion with the defaults records in its private block) must be where the density has come down from
the unstained mode (glass, and the counterstain's compression noise) to within 3x of the floor of the
valley before the stained pixels (the lowest bin between 0.05 and 0.4 OD), and at most 0.2 OD (DAB of 0.2 OD
is a tan anyone sees). The old default 0.05 fails the first check on both images, so the check can fail.
Images:
  - tests/data/skimage_ihc.png (scikit-image's IHC sample, FHL2 DAB on colon);
  - the Ki-67 scan tests/data/ihc/qupath_OS-2-ndpi.ome.tif, made DICOM by Debian's OrthancWSIDicomizer
    and decoded by pydicom (OrthancWSIDicomizer missing fails the test).
"""
import os
import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scalestain_testlib as lib  # noqa: E402

BIN = 0.01
VALLEY_FROM, VALLEY_TO = 0.05, 0.4
FLOOR_FACTOR = 3.0
MAX_CUTOFF = 0.2
OLD_DEFAULT = 0.05


def dab_concentration(rgb, rows):
    import numpy as np
    matrix = np.array([rows["hematoxylin"], rows["dab"], rows["residual"]], float)
    column = np.linalg.inv(matrix)[:, 1]
    od = -np.log10(np.maximum(rgb.reshape(-1, 3).astype(float), 1.0) / 255.0)
    return od @ column


def density_at(c, value, edges, hist):
    import numpy as np
    i = int(np.searchsorted(edges, value + 1e-9, side="right")) - 1
    return hist[i] / c.size


def check_image(fail, name, c, cutoff):
    """The default must be where the histogram has come down from the unstained mode (glass and
    counterstain, whose compression noise spreads it) to the floor of the valley before the stained pixels:
    within FLOOR_FACTOR of the lowest bin density between VALLEY_FROM and VALLEY_TO OD."""
    import numpy as np
    edges = np.arange(-0.1, 1.5 + BIN, BIN)
    hist, _ = np.histogram(c, bins=edges)
    density = hist / c.size
    lo, hi = (int(round((v - edges[0]) / BIN)) for v in (VALLEY_FROM, VALLEY_TO))
    floor_bin = lo + int(np.argmin(density[lo:hi]))
    floor = density[floor_bin]
    here, old = density_at(c, cutoff, edges, hist), density_at(c, OLD_DEFAULT, edges, hist)
    print(f"{name}: {c.size} px; valley floor {100 * floor:.3f} % per {BIN} OD bin at {edges[floor_bin]:.2f} OD; "
          f"at the default {cutoff:g}: {100 * here:.3f} % ({here / floor:.1f}x the floor), at {OLD_DEFAULT}: "
          f"{100 * old:.3f} % ({old / floor:.1f}x); pixels above the default {100 * np.mean(c > cutoff):.1f} %")
    fail.check(here <= FLOOR_FACTOR * floor,
               f"{name}: at the default cut-off {cutoff:g} the density is {here / floor:.1f}x the valley floor")
    fail.check(old > FLOOR_FACTOR * floor, f"{name}: {OLD_DEFAULT} passes too: the check proves nothing")


def main():
    args = lib.parse_args()
    lib.require_modules()
    import numpy as np
    import pydicom
    from PIL import Image
    fail = lib.Failures()
    # The cut-off a conversion with the defaults uses, from the private block of what it wrote.
    out = os.path.join(args.work, "defaults")
    lib.convert(args.cli, [os.path.join(args.data, "dicom", "w2d_raw.dicom")], out)
    derived = [f for f in lib.dicom_files(out) if f.endswith(".dcm")]
    block = lib.private_block(pydicom.dcmread(derived[0], stop_before_pixels=True)) if derived else None
    if not fail.check(block is not None and 0x05 in block, f"no private block with the OD range in {derived[:1]}"):
        fail.finish()
    cutoff = float(block[0x0E] if 0x0E in block else block[0x05])
    fail.check(0 < cutoff <= MAX_CUTOFF, f"the default cut-off {cutoff} is beyond {MAX_CUTOFF} OD")
    rows = lib.stain_preset_rows(args.cli)

    png = os.path.join(args.data, "skimage_ihc.png")
    check_image(fail, "skimage_ihc.png", dab_concentration(np.asarray(Image.open(png).convert("RGB")), rows), cutoff)

    folder = lib.ki67_scan_dicom(fail, args)
    levels = lib.source_levels([folder])
    base = lib.assemble(levels[0])[0]
    check_image(fail, "Ki-67 qupath_OS-2-ndpi", dab_concentration(base, rows), cutoff)
    fail.finish()


if __name__ == "__main__":
    main()
