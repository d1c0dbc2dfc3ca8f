"""`scalestain convert --preview`: what the preview takes from its source, how its argument is parsed, and the
summary's byte count.

  - Section and optical path: on hd_sm_image (Slice Thickness 0.01 mm, Imaged Volume Depth 10 um, an optical
    path with an ICC profile) and on w2d_raw given Slice Thickness 1, Imaged Volume Depth 1 and a
    described optical path (the values a real slide had when the preview wrote 0.004 / 4 and a generic
    path), every preview instance has the source's Slice Thickness, Imaged Volume Depth and optical path
    (identifier, description, illumination type and colour codes, ICC profile), and the Optical Path
    Identification of its frames names that path. The derived Scale Stain series keep the source's Slice
    Thickness and Imaged Volume Depth as well.
  - Geometry: each preview level has the Pixel Spacing, origin and Imaged Volume of the derived level of its
    size.
  - Labels: the label as printed ("0.625x" from the sensitivity line) and 'level 0' both write the preview;
    the blending factor may be left out. Bad values ('0,0.5', 'foo', '10x,2', a label the slide lacks,
    'level 7') exit 64 with one message, and leave no output folder.
  - Summary: the bytes the summary line reports equal the sizes of every file under the output folder,
    preview included.
"""
import os
import re
import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scalestain_testlib as lib  # noqa: E402

DATETIME = "20240102030405"


def thickness_of(ds):
    return float(ds.SharedFunctionalGroupsSequence[0].PixelMeasuresSequence[0].SliceThickness)


def codes(item, keyword):
    if keyword not in item:
        return None
    return [(str(c.CodeValue), str(c.CodingSchemeDesignator)) for c in item[keyword].value]


def path_summary(item):
    return {
        "id": str(item.get("OpticalPathIdentifier", "")),
        "description": str(item.get("OpticalPathDescription", "")),
        "illumination": codes(item, "IlluminationTypeCodeSequence"),
        "colour": codes(item, "IlluminationColorCodeSequence"),
        "icc": bytes(item.ICCProfile) if "ICCProfile" in item else None,
    }


def geometry_of(ds):
    pm = ds.SharedFunctionalGroupsSequence[0].PixelMeasuresSequence[0]
    o = ds.TotalPixelMatrixOriginSequence[0]
    return ([float(v) for v in pm.PixelSpacing], float(o.XOffsetInSlideCoordinateSystem),
            float(o.YOffsetInSlideCoordinateSystem), float(ds.ImagedVolumeWidth), float(ds.ImagedVolumeHeight))


def convert(cli, src, out, *extra, expect_ok=True):
    return lib.run_cli(cli, "convert", "--stain", "H-DAB", "--channel", "dab", "--codec", "rle", "--quiet",
                       "--content-datetime", DATETIME, "--out", out, *extra, src, expect_ok=expect_ok)


def summary_bytes(stdout):
    m = re.search(r"written \((\d+) bytes", stdout)
    return int(m.group(1)) if m else None


def disk_bytes(folder):
    total = 0
    for root, _, files in os.walk(folder):
        total += sum(os.path.getsize(os.path.join(root, f)) for f in files)
    return total


def check_preview(fail, name, src, out):
    import pydicom
    source = pydicom.dcmread(src, stop_before_pixels=True)
    files = lib.dicom_files(out)
    previews = [pydicom.dcmread(f) for f in files if "/preview-" in f]
    derived = [pydicom.dcmread(f) for f in files if "/sensitivity-" in f]
    if not fail.check(previews and derived, f"{name}: preview or derived series missing under {out}"):
        return
    want_path = path_summary(source.OpticalPathSequence[0])
    want_thickness = thickness_of(source)
    want_depth = float(source.ImagedVolumeDepth)
    derived_geometry = {(int(d.TotalPixelMatrixColumns), int(d.TotalPixelMatrixRows)): geometry_of(d)
                        for d in derived}
    for ds in previews + derived:
        where = f"{name} {ds.SeriesDescription} {ds.TotalPixelMatrixColumns}x{ds.TotalPixelMatrixRows}"
        fail.check(thickness_of(ds) == want_thickness,
                   f"{where}: Slice Thickness {thickness_of(ds)}, the source's is {want_thickness}")
        fail.check(float(ds.ImagedVolumeDepth) == want_depth,
                   f"{where}: Imaged Volume Depth {ds.ImagedVolumeDepth}, the source's is {want_depth}")
    for ds in previews:
        where = f"{name} preview {ds.TotalPixelMatrixColumns}x{ds.TotalPixelMatrixRows}"
        fail.check(len(ds.OpticalPathSequence) == 1 and int(ds.NumberOfOpticalPaths) == 1,
                   f"{where}: {len(ds.OpticalPathSequence)} optical paths")
        got = path_summary(ds.OpticalPathSequence[0])
        for key, value in want_path.items():
            if key == "icc" and value is None:
                fail.check(got["icc"], f"{where}: no ICC profile where the source has none")
                continue
            fail.check(got[key] == value, f"{where}: optical path {key} {str(got[key])[:80]}, "
                                          f"the source's is {str(value)[:80]}")
        frame_path = ds.SharedFunctionalGroupsSequence[0].OpticalPathIdentificationSequence[0].OpticalPathIdentifier
        fail.check(str(frame_path) == want_path["id"], f"{where}: frames name optical path {frame_path}")
        size = (int(ds.TotalPixelMatrixColumns), int(ds.TotalPixelMatrixRows))
        if size in derived_geometry:
            fail.check(geometry_of(ds) == derived_geometry[size],
                       f"{where}: geometry {geometry_of(ds)}, the derived level's is {derived_geometry[size]}")


def described_w2d(data, work):
    """w2d_raw with the section and optical path of a real slide: Slice Thickness 1, Imaged Volume Depth 1."""
    import pydicom
    from pydicom.dataset import Dataset
    ds = pydicom.dcmread(os.path.join(data, "dicom", "w2d_raw.dicom"))
    ds.ImagedVolumeDepth = 1.0
    ds.SharedFunctionalGroupsSequence[0].PixelMeasuresSequence[0].SliceThickness = "1"
    path = Dataset()
    path.OpticalPathIdentifier = "OP-7"
    path.OpticalPathDescription = "Generic brightfield path"
    illumination = Dataset()
    illumination.CodeValue, illumination.CodingSchemeDesignator = "111741", "DCM"
    illumination.CodeMeaning = "Transmission illumination"
    path.IlluminationTypeCodeSequence = [illumination]
    colour = Dataset()
    colour.CodeValue, colour.CodingSchemeDesignator, colour.CodeMeaning = "414298005", "SCT", "Full Spectrum"
    path.IlluminationColorCodeSequence = [colour]
    ds.OpticalPathSequence = [path]
    ds.NumberOfOpticalPaths = 1
    identification = Dataset()
    identification.OpticalPathIdentifier = "OP-7"
    ds.SharedFunctionalGroupsSequence[0].OpticalPathIdentificationSequence = [identification]
    out = os.path.join(work, "w2d_described.dcm")
    ds.save_as(out)
    return out


def main():
    args = lib.parse_args()
    lib.require_modules()
    fail = lib.Failures()
    lib.fresh_dir(args.work)

    hd = os.path.join(args.data, "dicom", "hd_sm_image.dcm")
    w2d = described_w2d(args.data, args.work)
    for name, src in (("hd_sm_image", hd), ("w2d described", w2d)):
        out = os.path.join(args.work, "out-" + name.split()[0])
        lib.fresh_dir(out)
        result = convert(args.cli, src, out, "--preview", "level 0,0.6")
        check_preview(fail, name, src, out)
        reported = summary_bytes(result.stdout)
        fail.check(reported == disk_bytes(out),
                   f"{name}: summary reports {reported} bytes, {disk_bytes(out)} on disk:\n{result.stdout}")

    # The label as the sensitivity line prints it, without a blending factor.
    out = os.path.join(args.work, "out-label")
    lib.fresh_dir(out)
    listed = convert(args.cli, w2d, out)
    labels = re.findall(r"sensitivity (\S+) \(source level 0\)",
                        lib.run_cli(args.cli, "convert", "--stain", "H-DAB", "--channel", "dab", "--out",
                                    os.path.join(args.work, "out-list"), w2d).stdout)
    if fail.check(labels, f"no sensitivity line for source level 0:\n{listed.stdout}"):
        lib.fresh_dir(out)
        result = convert(args.cli, w2d, out, "--preview", labels[0])
        fail.check(lib.dicom_files(os.path.join(out)) and
                   any("/preview-" in f for f in lib.dicom_files(out)), f"--preview {labels[0]}: no preview")
        fail.check(summary_bytes(result.stdout) == disk_bytes(out),
                   f"--preview {labels[0]}: summary {summary_bytes(result.stdout)} bytes, {disk_bytes(out)} on disk")

    for bad in ("0,0.5", "foo", "10x,2", "3x,0.5", "level 7", ",0.5"):
        out = os.path.join(args.work, "out-bad")
        lib.fresh_dir(out)
        os.rmdir(out)
        result = convert(args.cli, w2d, out, "--preview", bad, expect_ok=False)
        fail.check(result.returncode == 64, f"--preview '{bad}': exit {result.returncode}, expected 64:\n"
                                            f"{result.stderr}")
        fail.check(not os.path.exists(out), f"--preview '{bad}': {out} was created")
        fail.check(result.stderr.strip() and len(result.stderr.strip().splitlines()) == 1,
                   f"--preview '{bad}': stderr is not one line:\n{result.stderr}")
    fail.finish()


if __name__ == "__main__":
    main()
