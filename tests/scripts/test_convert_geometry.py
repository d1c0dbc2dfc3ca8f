"""Geometry, Frame of Reference and colour of the derived series, checked with pydicom against the source.

Inputs: a synthetic slide of odd size (`scalestain synth`, 1101x777, so every level below the base is an odd
halving), real single-level slides from tests/data (w2d_raw, gmi_camelyon_jpeg, hd_sm_image), the real
12-level cmu1 series from ../shared/data/real when present, and w2d_raw without its Frame of Reference UID.
Each is converted with --keep-start-level, so that every start level is written too.

For every derived series (sensitivity-*/):
  - every level whose Total Pixel Matrix size equals a source level's has exactly that level's Pixel
    Spacing, Total Pixel Matrix Origin, Imaged Volume Width and Height and Frame of Reference UID;
  - Imaged Volume Width / Height are the same on every level, and equal the start level's in the source
    (from the private block's start level index); every level's Pixel Spacing is that extent over its
    pixels (rows and columns separately, to DS precision);
  - the one optical path carries a Palette Color Lookup Table: 256 entries from 0, 16 bits, first entry
    black, last entry the stain's colour as `scalestain stains` prints it (x 257), linear in between.
A source without Frame of Reference: convert prints a note saying so, and every derived series and the
preview share one Frame of Reference UID, the same in a second run.
"""
import glob
import os
import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scalestain_testlib as lib  # noqa: E402

DATETIME = "20240102030405"
DS_RELATIVE = 1e-10  # DS holds 16 characters: 11-12 significant digits below 0.01 mm; the old error was ~1e-3


def f32(value):
    import numpy as np
    return float(np.float32(value))


def spacing_of(ds):
    return [float(v) for v in ds.SharedFunctionalGroupsSequence[0].PixelMeasuresSequence[0].PixelSpacing]


def origin_of(ds):
    if "TotalPixelMatrixOriginSequence" not in ds:
        return None
    item = ds.TotalPixelMatrixOriginSequence[0]
    return [float(item.XOffsetInSlideCoordinateSystem), float(item.YOffsetInSlideCoordinateSystem)]


def volume_of(ds):
    if "ImagedVolumeWidth" not in ds or "ImagedVolumeHeight" not in ds:
        return None
    return [float(ds.ImagedVolumeWidth), float(ds.ImagedVolumeHeight)]


def size_of(ds):
    return int(ds.TotalPixelMatrixColumns), int(ds.TotalPixelMatrixRows)


def close(a, b):
    return abs(a - b) <= DS_RELATIVE * max(abs(a), abs(b))


def palette_entries(item, name):
    import numpy as np
    descriptor = [int(v) for v in lib.as_list(item[f"{name}PaletteColorLookupTableDescriptor"].value)]
    data = np.frombuffer(item[f"{name}PaletteColorLookupTableData"].value, dtype="<u2")
    return descriptor, data


def check_palette(fail, where, ds, colour):
    path = ds.OpticalPathSequence[0]
    if not fail.check("PaletteColorLookupTableSequence" in path, f"{where}: optical path has no palette"):
        return
    item = path.PaletteColorLookupTableSequence[0]
    for channel, name in enumerate(("Red", "Green", "Blue")):
        descriptor, data = palette_entries(item, name)
        fail.check(descriptor == [256, 0, 16], f"{where}: {name} descriptor {descriptor}, expected 256\\0\\16")
        if not fail.check(len(data) == 256, f"{where}: {name} palette has {len(data)} entries"):
            continue
        fail.check(int(data[0]) == 0, f"{where}: {name} palette starts at {int(data[0])}, not black")
        fail.check(int(data[255]) == colour[channel] * 257,
                   f"{where}: {name} palette ends at {int(data[255])}, expected {colour[channel] * 257}")
        expected = [round(colour[channel] * 257 * v / 255) for v in range(256)]
        worst = max(abs(int(a) - b) for a, b in zip(data, expected))
        fail.check(worst <= 1, f"{where}: {name} palette off a linear ramp by {worst}")


def check_conversion(fail, name, source_paths, out, colour):
    import pydicom
    files = [f for p in source_paths for f in (lib.dicom_files(p) if os.path.isdir(p) else [p])]
    datasets = []
    for f in files:
        try:
            datasets.append(pydicom.dcmread(f, stop_before_pixels=True))
        except pydicom.errors.InvalidDicomError:
            continue  # synth's ground truth, TIFF
    sources = lib.group_levels([d for d in datasets if str(d.SOPClassUID) == lib.WSI_SOP_CLASS])
    by_size = {size_of(level[0]): level[0] for level in sources}
    pyramids = lib.derived_pyramids(out)
    fail.check(pyramids, f"{name}: no derived series")
    matched = 0
    for folder, levels in pyramids.items():
        start = lib.private_block(levels[0][0])
        start_source = sources[int(start[0x07])][0]
        want_volume = volume_of(start_source)
        if want_volume is None:
            s = spacing_of(start_source)
            want_volume = [f32(size_of(start_source)[0] * s[1]), f32(size_of(start_source)[1] * s[0])]
        fors = set()
        for k, level in enumerate(levels):
            for ds in level:
                where = f"{name} {folder} level {k} ({size_of(ds)[0]}x{size_of(ds)[1]})"
                fors.add(str(ds.FrameOfReferenceUID))
                got_volume = volume_of(ds)
                fail.check(got_volume == want_volume,
                           f"{where}: Imaged Volume {got_volume}, the start level's is {want_volume}")
                sp = spacing_of(ds)
                columns, rows = size_of(ds)
                source = by_size.get(size_of(ds))
                if source is not None and volume_of(source) is not None:
                    matched += 1
                    fail.check(sp == spacing_of(source),
                               f"{where}: Pixel Spacing {sp}, the source level's is {spacing_of(source)}")
                    fail.check(origin_of(ds) == origin_of(source) or origin_of(source) is None,
                               f"{where}: origin {origin_of(ds)}, the source level's is {origin_of(source)}")
                    fail.check(volume_of(ds) == volume_of(source),
                               f"{where}: Imaged Volume {volume_of(ds)}, the source level's is {volume_of(source)}")
                    fail.check(str(ds.FrameOfReferenceUID) == str(source.get("FrameOfReferenceUID", "")),
                               f"{where}: Frame of Reference {ds.FrameOfReferenceUID}, the source level's is "
                               f"{source.get('FrameOfReferenceUID')}")
                elif k > 0 or source is None:
                    # Not a source level's size: the start level's extent over this level's pixels.
                    extent = [float(want_volume[1]), float(want_volume[0])]
                    fail.check(close(sp[0], extent[0] / rows) and close(sp[1], extent[1] / columns),
                               f"{where}: Pixel Spacing {sp}, expected {extent[0] / rows}\\{extent[1] / columns}")
                    fail.check(origin_of(ds) == origin_of(start_source) or origin_of(start_source) is None,
                               f"{where}: origin {origin_of(ds)}, the start level's is {origin_of(start_source)}")
                check_palette(fail, where, ds, colour)
        fail.check(len(fors) == 1, f"{name} {folder}: Frame of Reference UIDs {fors}")
    return matched


def convert(cli, name, inputs, out, *extra):
    lib.fresh_dir(out)
    return lib.run_cli(cli, "convert", "--stain", "H-DAB", "--channel", "dab", "--codec", "uncompressed",
                       "--keep-start-level", "--content-datetime", DATETIME, "--out", out, *extra, *inputs)


def strip_frame_of_reference(src, dst):
    import pydicom
    ds = pydicom.dcmread(src)
    del ds.FrameOfReferenceUID
    ds.save_as(dst)


def main():
    args = lib.parse_args()
    lib.require_modules()
    fail = lib.Failures()
    colour = lib.stain_colour(args.cli)
    if not fail.check(colour is not None, "no DAB colour in `scalestain stains`"):
        fail.finish()

    cases = []
    slide = lib.fresh_dir(os.path.join(args.work, "synth"))
    lib.run_cli(args.cli, "synth", "--out", slide, "--width", "1101", "--height", "777", "--tile", "128",
                "--codec", "uncompressed", "--seed", "3")
    cases.append(("synth 1101x777", [slide], True))
    for f in ("w2d_raw.dicom", "gmi_camelyon_jpeg.dcm", "hd_sm_image.dcm"):
        cases.append((f, [os.path.join(args.data, "dicom", f)], False))
    cmu1 = os.path.join(args.shared, "cmu1_small_region_series")
    if os.path.isdir(cmu1):
        cases.append(("cmu1", [cmu1], False))
    else:
        print(f"note: {cmu1} absent, the 12-level real series is not checked")

    for name, inputs, expect_matches in cases:
        out = os.path.join(args.work, "out-" + name.split()[0].replace(".", "_"))
        convert(args.cli, name, inputs, out, "--palette")
        matched = check_conversion(fail, name, inputs, out, colour)
        if expect_matches:
            # Every level of a synthetic pyramid has a derived level of its size, in each pyramid below it.
            fail.check(matched >= 5, f"{name}: only {matched} derived instances had a source level's size")

    # Without --palette (the default) no palette: Orthanc's DICOMweb would hand it to dicom-microscopy-viewer
    # as a BulkDataURI, which that viewer refuses.
    out = os.path.join(args.work, "out-default")
    convert(args.cli, "default", [os.path.join(args.data, "dicom", "w2d_raw.dicom")], out)
    for ds in lib.read_instances(lib.dicom_files(out)):
        fail.check("PaletteColorLookupTableSequence" not in ds.OpticalPathSequence[0],
                   f"default conversion: {ds.SOPInstanceUID} has a palette without --palette")

    # No Frame of Reference: a note, and one shared, deterministic UID for every derived series and the preview.
    src = os.path.join(args.work, "no-for.dcm")
    strip_frame_of_reference(os.path.join(args.data, "dicom", "w2d_raw.dicom"), src)
    seen = []
    for run in ("a", "b"):
        out = os.path.join(args.work, f"out-no-for-{run}")
        result = convert(args.cli, "no FoR", [src], out, "--preview", "level 0")
        fail.check("Frame of Reference" in result.stderr, f"no FoR: no note on stderr:\n{result.stderr}")
        fors = {str(ds.FrameOfReferenceUID) for ds in lib.read_instances(lib.dicom_files(out))}
        fail.check(len(fors) == 1, f"no FoR run {run}: Frame of Reference UIDs {fors}")
        fail.check(glob.glob(os.path.join(out, "*", "preview-*")), f"no FoR run {run}: no preview written")
        seen.append(fors)
    fail.check(seen[0] == seen[1], f"no FoR: the two runs differ: {seen}")
    fail.finish()


if __name__ == "__main__":
    main()
