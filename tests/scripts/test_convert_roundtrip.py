"""`scalestain convert` pixels against numpy, read back with pydicom.

For each real input (an uncompressed, a JPEG 2000 lossless and, when ../shared is present, a 12-level JPEG
series) and each lossless output codec pydicom decodes itself (uncompressed, RLE), every derived pyramid is
reassembled from its frames and checked:
  - the first level (with the default settings the start level is left out, so the first is half of it)
    equals the max-pool 2x2 of the importance map computed here from the SOURCE pixels of the start level
    (decoded by pydicom and pillow, not by the product) with pipeline/deconvolver.hpp's formula and the OD
    vectors of the private block, within +-1 grey level (rounding of the product's lookup tables); for a JPEG source, whose decode
    may differ slightly between libjpeg builds, at most 0.5 % of the pixels may differ by 2 and none by more;
  - each next level equals max-pool 2x2 (ceil, odd edges from the pixels that exist) of the previous one,
    exactly, and the last level fits in one tile while the one before does not;
  - every frame position is covered and the first level is half the size of the source level the private
    block names.
The first codec runs once more with --keep-start-level: then the first level is the start level itself,
checked against the importance map directly.
"""
import os
import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scalestain_testlib as lib  # noqa: E402


def main():
    args = lib.parse_args()
    lib.require_modules()
    inputs = [("w2d_raw", [os.path.join(args.data, "dicom", "w2d_raw.dicom")]),
              ("gmi_camelyon_j2k", [os.path.join(args.data, "dicom", "gmi_camelyon_j2k.dcm")])]
    cmu = os.path.join(args.shared, "cmu1_small_region_series")
    if os.path.isdir(cmu):
        inputs.append(("cmu1_series", [cmu]))
    else:
        print(f"note: {cmu} absent, the JPEG 12-level series is not checked")

    fail = lib.Failures()
    pyramids_checked = 0
    # Every codec with the default settings, and the first with the start levels kept as well.
    runs = [(codec, []) for codec in lib.native_lossless_codecs(args.cli)]
    runs.append((runs[0][0], ["--keep-start-level"]))
    for codec, extra in runs:
        for label, paths in inputs:
            name = f"{label}-{codec}" + ("-keep" if extra else "")
            out = os.path.join(args.work, name)
            lib.convert(args.cli, paths, out, *extra, codec=codec)
            sources = lib.source_levels(paths)
            pyramids = lib.derived_pyramids(out)
            fail.check(len(pyramids) > 0, f"{name}: no derived pyramid written")
            for folder, levels in pyramids.items():
                start = lib.check_derived_pyramid(fail, f"{name} {folder}", levels, sources)
                fail.check((start is not None) == bool(extra),
                           f"{name} {folder}: the series {'lacks' if extra else 'holds'} its start level")
                pyramids_checked += 1
    expected_cmu = 3  # levels 0-2 of the 12 are larger than one 500 px tile
    if os.path.isdir(cmu):
        fail.check(len(lib.derived_pyramids(os.path.join(args.work, "cmu1_series-uncompressed"))) == expected_cmu,
                   f"cmu1 series: expected {expected_cmu} pyramids")
    print(f"{pyramids_checked} pyramids checked")
    fail.finish()


if __name__ == "__main__":
    main()
