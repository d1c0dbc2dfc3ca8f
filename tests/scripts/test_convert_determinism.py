"""`scalestain convert` gives the same output for the same input.

  - Two conversions into different folders with a fixed --content-datetime give the same file names (UIDs
    are derived from the source) and byte-identical files, for the uncompressed, JPEG 2000 and (when offered)
    RLE codecs; the fixed date and time are the ones written.
  - A conversion without --content-datetime has the same UIDs and, read with pydicom, the same attributes
    and pixels apart from the date and time ones.
  - --threads 1, 2 and 4 give byte-identical files (the strip is split in column chunks per thread, and the
    median gate reads across their edges and one strip ahead), also with the start level kept.
  - A malformed --content-datetime is refused before any work, naming the option.
"""
import filecmp
import os
import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scalestain_testlib as lib  # noqa: E402

FIXED = "20240229123456"
DATE_TIME_KEYWORDS = {"SeriesDate", "SeriesTime", "ContentDate", "ContentTime", "AcquisitionDateTime"}


def relative_files(root):
    return sorted(os.path.relpath(p, root) for p in lib.dicom_files(root))


def compare_trees(fail, name, a, b):
    files_a, files_b = relative_files(a), relative_files(b)
    if not fail.check(files_a == files_b and files_a, f"{name}: file names differ or none written:\n{files_a}\n{files_b}"):
        return
    differing = [f for f in files_a if not filecmp.cmp(os.path.join(a, f), os.path.join(b, f), shallow=False)]
    fail.check(not differing, f"{name}: {len(differing)} of {len(files_a)} files differ, e.g. {differing[:2]}")
    print(f"{name}: {len(files_a)} files, {len(files_a) - len(differing)} byte-identical")


def dataset_without_dates(path):
    import pydicom
    ds = pydicom.dcmread(path)
    for keyword in DATE_TIME_KEYWORDS:
        if keyword in ds:
            delattr(ds, keyword)
    return ds


def main():
    args = lib.parse_args()
    lib.require_modules()
    fail = lib.Failures()
    j2k_source = [os.path.join(args.data, "dicom", "gmi_camelyon_j2k.dcm")]
    raw_source = [os.path.join(args.data, "dicom", "w2d_raw.dicom")]
    work = args.work

    for codec in sorted(set(lib.native_lossless_codecs(args.cli)) | {"j2k"}):
        a = os.path.join(work, f"{codec}-a")
        b = os.path.join(work, f"{codec}-b")
        lib.convert(args.cli, j2k_source, a, "--content-datetime", FIXED, codec=codec)
        lib.convert(args.cli, j2k_source, b, "--content-datetime", FIXED, codec=codec)
        compare_trees(fail, f"{codec}: twice with a fixed date", a, b)

    import pydicom
    fixed = os.path.join(work, "uncompressed-a")
    first = pydicom.dcmread(lib.dicom_files(fixed)[0], stop_before_pixels=True)
    fail.check(first.ContentDate == FIXED[:8] and first.ContentTime == FIXED[8:],
               f"--content-datetime {FIXED} wrote Content Date/Time {first.ContentDate} {first.ContentTime}")

    now = os.path.join(work, "uncompressed-now")
    lib.convert(args.cli, j2k_source, now)
    files_fixed, files_now = relative_files(fixed), relative_files(now)
    fail.check(files_fixed == files_now, "without --content-datetime the UIDs (file names) change")
    for f in sorted(set(files_fixed) & set(files_now)):
        x, y = dataset_without_dates(os.path.join(fixed, f)), dataset_without_dates(os.path.join(now, f))
        fail.check(x == y, f"{f}: attributes or pixels differ between runs beyond the dates")

    threads_sources = [("gmi_camelyon_j2k", j2k_source), ("w2d_raw", raw_source)]
    cmu = os.path.join(args.shared, "cmu1_small_region_series")
    if os.path.isdir(cmu):
        threads_sources.append(("cmu1_series", [cmu]))
    for label, paths in threads_sources:
        one = os.path.join(work, f"{label}-threads1")
        lib.convert(args.cli, paths, one, "--threads", "1", "--keep-start-level", "--content-datetime", FIXED)
        for threads in (2, 4):
            other = os.path.join(work, f"{label}-threads{threads}")
            lib.convert(args.cli, paths, other, "--threads", str(threads), "--keep-start-level", "--content-datetime",
                        FIXED)
            compare_trees(fail, f"{label}: --threads 1 vs {threads}", one, other)

    bad = lib.run_cli(args.cli, "convert", "--stain", "H-DAB", "--channel", "dab", "--out",
                      os.path.join(work, "bad"), "--content-datetime", "2024-02-29", *raw_source, expect_ok=False)
    fail.check(bad.returncode != 0 and "--content-datetime" in bad.stderr,
               f"a malformed --content-datetime gave exit {bad.returncode}: {bad.stderr.strip()!r}")
    fail.check(not os.path.exists(os.path.join(work, "bad")) or not lib.dicom_files(os.path.join(work, "bad")),
               "a malformed --content-datetime still wrote files")
    fail.finish()


if __name__ == "__main__":
    main()
