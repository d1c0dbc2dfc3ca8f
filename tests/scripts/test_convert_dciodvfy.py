"""Derived instances of `scalestain convert` pass dicom3tools' dciodvfy, also from sparse real-world input.

  - Every derived instance of the real inputs (uncompressed, JPEG 2000 and, with ../shared, the JPEG
    12-level series), written with the JPEG 2000 codec, and of the smallest input written
    uncompressed and RLE, gives no dciodvfy line starting with "Error".
  - The real Ki-67 IHC slide qupath_OS-2-ndpi.ome.tif is made into a DICOM WSI series by Debian's
    OrthancWSIDicomizer without a dataset file: no Frame of Reference, no Type 2 attributes, frames stored
    TILED_SPARSE out of order. That source fails dciodvfy (its error count is printed); its conversion must
    not, shares one made-up Frame of Reference over all its pyramids and the source's study, its pixels pass the same round-trip checks as test_convert_roundtrip.py, and its DAB map is
    sensible for Ki-67: some nuclei are positive, most of the slide is not (0.5 % < nonzero < 40 %).
"""
import os
import shutil
import subprocess
import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scalestain_testlib as lib  # noqa: E402

DICOMIZER = shutil.which("OrthancWSIDicomizer") or "/usr/bin/OrthancWSIDicomizer"
KI67_NONZERO = (0.005, 0.40)


def check_all(fail, label, out):
    files = lib.dicom_files(out)
    fail.check(len(files) > 0, f"{label}: no derived instance under {out}")
    for f in files:
        errors = lib.dciodvfy_errors(f)
        fail.check(not errors, f"{label}: dciodvfy {os.path.relpath(f, out)}:\n  " + "\n  ".join(errors[:10]))
    print(f"{label}: {len(files)} derived instances through dciodvfy")


def main():
    args = lib.parse_args()
    lib.require_modules()
    lib.require_tool("dciodvfy", "dicom3tools")
    fail = lib.Failures()
    inputs = [("w2d_raw", [os.path.join(args.data, "dicom", "w2d_raw.dicom")]),
              ("gmi_camelyon_j2k", [os.path.join(args.data, "dicom", "gmi_camelyon_j2k.dcm")])]
    cmu = os.path.join(args.shared, "cmu1_small_region_series")
    if os.path.isdir(cmu):
        inputs.append(("cmu1_series", [cmu]))
    # Every input with JPEG 2000; the other lossless encodings of pixel data on the smallest input.
    runs = [(label, paths, "j2k") for label, paths in inputs]
    runs += [(inputs[0][0], inputs[0][1], codec) for codec in lib.native_lossless_codecs(args.cli)]
    for label, paths, codec in runs:
        out = os.path.join(args.work, f"{label}-{codec}")
        lib.convert(args.cli, paths, out, codec=codec)
        check_all(fail, f"{label} ({codec})", out)

    tif = os.path.join(args.data, "ihc", "qupath_OS-2-ndpi.ome.tif")
    if not os.path.exists(tif):
        tif = os.path.join(args.shared, "ihc", "qupath_OS-2-ndpi.ome.tif")
    if not os.path.exists(DICOMIZER):
        lib.fail(f"{DICOMIZER} missing: install orthanc-wsi")
    if not os.path.exists(tif):
        print("note: qupath_OS-2-ndpi.ome.tif is neither in --data/ihc nor --shared/ihc: not checked")
    else:
        source = lib.fresh_dir(os.path.join(args.work, "orthanc-source"))
        made = subprocess.run([DICOMIZER, "--folder", source, "--pyramid", "1", "--threads", "2", tif],
                              capture_output=True, text=True)
        if not fail.check(made.returncode == 0, f"OrthancWSIDicomizer exited {made.returncode}: {made.stderr[-500:]}"):
            fail.finish()
        source_errors = sum(len(lib.dciodvfy_errors(f)) for f in lib.dicom_files(source))
        print(f"OrthancWSIDicomizer output: {len(lib.dicom_files(source))} files, {source_errors} dciodvfy errors")
        out = os.path.join(args.work, "orthanc-derived")
        # With the start levels, whose DAB map is checked below.
        lib.convert(args.cli, [source], out, "--keep-start-level")
        check_all(fail, "Ki-67 via OrthancWSIDicomizer", out)
        sources = lib.source_levels([source])
        pyramids = lib.derived_pyramids(out)
        fail.check(len(pyramids) >= 1, "Ki-67: no pyramid")
        # The source has no Frame of Reference: one is made up, the same for every pyramid of the slide.
        frames = {str(ds.get("FrameOfReferenceUID", "")) for levels in pyramids.values() for lv in levels for ds in lv}
        fail.check(len(frames) == 1 and "" not in frames, f"Ki-67: derived Frame of Reference UIDs {frames}")
        studies = {str(ds.StudyInstanceUID) for levels in pyramids.values() for lv in levels for ds in lv}
        fail.check(studies == {str(sources[0][0].StudyInstanceUID)}, f"Ki-67: derived studies {studies}")
        for folder, levels in pyramids.items():
            start = lib.check_derived_pyramid(fail, f"Ki-67 {folder}", levels, sources)
            if start is not None and int(lib.private_block(levels[0][0])[0x07]) == 0:
                nonzero = float((start > 0).mean())
                lo, hi = KI67_NONZERO
                print(f"Ki-67 base level DAB map: nonzero {100 * nonzero:.2f} %, mean {start.mean():.2f}")
                fail.check(lo < nonzero < hi, f"Ki-67 DAB nonzero fraction {nonzero:.4f} outside {KI67_NONZERO}")
    fail.finish()


if __name__ == "__main__":
    main()
