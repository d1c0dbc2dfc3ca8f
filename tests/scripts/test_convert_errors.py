"""`scalestain convert` on inputs it cannot use.

  - A file of another SOP class (Slide Coordinates Microscopic Image), a grayscale slide (16-bit
    MONOCHROME2) and a Microscopy Bulk Simple Annotations file: non-zero exit, nothing written, and exactly
    one stderr line, naming the file and the reason (the SOP class, the photometric interpretation).
  - A path that does not exist: non-zero exit, the path named.
  - A folder with a good slide and a grayscale one: the good one is converted (exit 0, its pyramid on disk)
    and the bad one is reported on stderr by name.
  - A folder of two unusable files: non-zero exit and both reported.
  - A Total Pixel Matrix of 10^9 x 10^9: exit 69 naming the attribute and the limit (not std::bad_alloc).
  - A JPEG slide cut in half (every frame broken): exit 65, "all 12 frames are broken".
"""
import os
import shutil
import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scalestain_testlib as lib  # noqa: E402


def convert_expecting_failure(args, inputs, out):
    lib.fresh_dir(out)
    return lib.run_cli(args.cli, "convert", "--stain", "H-DAB", "--channel", "dab", "--codec", "uncompressed",
                       "--out", out, *inputs, expect_ok=False)


def main():
    args = lib.parse_args()
    fail = lib.Failures()
    dicom = os.path.join(args.data, "dicom")
    wrong_class = os.path.join(dicom, "gmi_test_slide_coordinates.dcm")
    grayscale = os.path.join(dicom, "hd_sm_image_grayscale.dcm")
    annotations = os.path.join(dicom, "hd_sm_annotations.dcm")
    good = os.path.join(dicom, "w2d_raw.dicom")

    cases = [(wrong_class, ["1.2.840.10008.5.1.4.1.1.77.1.3"]),
             (grayscale, ["MONOCHROME2", "RGB"]),
             (annotations, ["1.2.840.10008.5.1.4.1.1.91.1"])]
    for i, (path, reasons) in enumerate(cases):
        out = os.path.join(args.work, f"bad-{i}")
        r = convert_expecting_failure(args, [path], out)
        lines = [line for line in r.stderr.splitlines() if line.strip()]
        name = os.path.basename(path)
        print(f"{name}: exit {r.returncode}: {r.stderr.strip()}")
        fail.check(r.returncode != 0, f"{name}: exit 0")
        fail.check(len(lines) == 1, f"{name}: {len(lines)} stderr lines, expected one: {lines}")
        fail.check(bool(lines) and path in lines[0] and all(w in lines[0] for w in reasons),
                   f"{name}: stderr {lines} does not name the file and {reasons}")
        fail.check(not lib.dicom_files(out), f"{name}: files were written: {lib.dicom_files(out)[:3]}")

    missing = os.path.join(args.work, "no-such-slide.dcm")
    r = convert_expecting_failure(args, [missing], os.path.join(args.work, "missing"))
    fail.check(r.returncode != 0 and missing in r.stderr, f"missing input: exit {r.returncode}, {r.stderr.strip()!r}")

    mixed = lib.fresh_dir(os.path.join(args.work, "mixed-in"))
    shutil.copy(good, mixed)
    shutil.copy(grayscale, mixed)
    out = os.path.join(args.work, "mixed-out")
    r = lib.convert(args.cli, [mixed], out, codec="uncompressed")
    bad_copy = os.path.join(mixed, os.path.basename(grayscale))
    fail.check(bad_copy in r.stderr and "MONOCHROME2" in r.stderr,
               f"mixed folder: the grayscale file is not reported: {r.stderr.strip()!r}")
    written = lib.dicom_files(out)
    fail.check(len(written) == 2,
               f"mixed folder: {len(written)} derived files, expected the 2 levels of w2d_raw below its start level")

    # A Total Pixel Matrix of 10^9 x 10^9: refused by name before anything is allocated (it once ended in
    # std::bad_alloc, "internal error", exit 70).
    import pydicom
    huge = os.path.join(lib.fresh_dir(os.path.join(args.work, "huge-in")), "huge.dcm")
    ds = pydicom.dcmread(good)
    ds.TotalPixelMatrixRows = ds.TotalPixelMatrixColumns = 10**9
    ds.save_as(huge)
    out = os.path.join(args.work, "huge-out")
    r = convert_expecting_failure(args, [huge], out)
    print(f"huge.dcm: exit {r.returncode}: {r.stderr.strip()}")
    fail.check(r.returncode == 69, f"Total Pixel Matrix 10^9: exit {r.returncode}, expected 69 (unsupported)")
    fail.check("Total Pixel Matrix Rows (0048,0007): 1000000000 exceeds 524288" in r.stderr and huge in r.stderr,
               f"Total Pixel Matrix 10^9: stderr {r.stderr.strip()!r} does not name the file and the attribute")
    fail.check("internal" not in r.stderr, f"Total Pixel Matrix 10^9: {r.stderr.strip()!r}")
    fail.check(not lib.dicom_files(out), "Total Pixel Matrix 10^9: files were written")

    # A JPEG slide cut in half: every frame's fragment is unreadable, so the conversion fails with that
    # reason instead of writing a series of background (it once exited 0 with "12 broken frames").
    truncated = os.path.join(lib.fresh_dir(os.path.join(args.work, "truncated-in")), "truncated.dcm")
    with open(os.path.join(dicom, "w2d_jpeg.dicom"), "rb") as f:
        whole = f.read()
    with open(truncated, "wb") as f:
        f.write(whole[:len(whole) // 2])
    r = convert_expecting_failure(args, [truncated], os.path.join(args.work, "truncated-out"))
    print(f"truncated.dcm: exit {r.returncode}: {r.stderr.strip().splitlines()[-1:]}")
    fail.check(r.returncode == 65, f"truncated: exit {r.returncode}, expected 65 (corrupt data)")
    fail.check("all 12 frames are broken" in r.stderr, f"truncated: stderr {r.stderr.strip()!r}")

    both_bad = lib.fresh_dir(os.path.join(args.work, "bad-in"))
    shutil.copy(wrong_class, both_bad)
    shutil.copy(grayscale, both_bad)
    r = convert_expecting_failure(args, [both_bad], os.path.join(args.work, "bad-out"))
    fail.check(r.returncode != 0, "a folder of unusable files: exit 0")
    for f in (wrong_class, grayscale):
        fail.check(os.path.join(both_bad, os.path.basename(f)) in r.stderr,
                   f"a folder of unusable files: {os.path.basename(f)} not reported: {r.stderr.strip()!r}")
    fail.finish()


if __name__ == "__main__":
    main()
