"""Metadata of the derived series of `scalestain convert`, read back with pydicom and `scalestain info`.

Converted with a non-default optical density range so that "what was asked" differs from the defaults:
  - every derived instance carries the SCALESTAIN 1.0 private block (dicom/PRIVATE_TAGS.md), found through
    its creator, with the preset, the channel names, OD vectors equal to `scalestain stains` and to Ruifrok &
    Johnston's published H and DAB vectors, the target channel, the asked OD range, the start level (the
    source level twice the size of the series' first level, as the start level is left out by default), its
    pixel spacing and nominal magnification (10 um / spacing
    rounded to 40x * 2^k) and the sensitivity label;
  - Study Instance UID equals the source's, the Frame of Reference UID is the start level's (the source
    base level's, unless the source gives its levels different ones, as cmu1 does), the
    Source Image Sequence names exactly the instances of the source level the map was computed from (with
    their SOP class);
  - Pixel Spacing at each level is the start level's extent (Imaged Volume Width/Height, else its pixels
    times its spacing) over the level's pixels, or a source level's own spacing when the level has its size
    (not the start level's spacing times 2^(k+1), which makes odd-sized levels cover more than the slide);
    Series Description is
    "Scale Stain DAB, sensitivity <label>"; the series UIDs are new and one per pyramid;
  - `scalestain info` on the output prints each pyramid's stain line.
"""
import math
import os
import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scalestain_testlib as lib  # noqa: E402

OD_BACKGROUND = 0.1  # with the median gate: a pixel at or above it is kept whatever its neighbours
OD_FULL = 1.5
GATE_SIZE = 5
GATE_FLOOR = 0.05  # the gate's floor: the OD mapped to 0
# Ruifrok & Johnston 2001, Table 1 (as normalised by the ImageJ plugin): hematoxylin and DAB.
RUIFROK = {"hematoxylin": (0.650, 0.704, 0.286), "dab": (0.268, 0.570, 0.776)}


def unit(v):
    n = math.sqrt(sum(x * x for x in v))
    return [x / n for x in v]


def nominal_magnification(spacing_mm):
    mag = 0.010 / spacing_mm
    return 40.0 * 2.0 ** round(math.log2(mag / 40.0))


def spacing_of(ds):
    return [float(x) for x in ds.SharedFunctionalGroupsSequence[0].PixelMeasuresSequence[0].PixelSpacing]


def check_block(fail, name, ds, stains, source_index, source_spacing):
    block = lib.private_block(ds)
    if not fail.check(block is not None, f"{name}: no {lib.PRIVATE_CREATOR} private block"):
        return None
    names = [str(x) for x in lib.as_list(block.get(0x02))]
    fail.check(str(block.get(0x01)) == "H-DAB", f"{name}: preset {block.get(0x01)!r}")
    fail.check(names == ["hematoxylin", "dab", "residual"], f"{name}: channel names {names}")
    vectors = [float(x) for x in lib.as_list(block.get(0x03))]
    fail.check(len(vectors) == 9, f"{name}: {len(vectors)} OD values, not 9")
    rows = [vectors[i:i + 3] for i in range(0, len(vectors), 3)]
    for ch, row in zip(names, rows):
        printed = stains.get(ch)
        fail.check(printed is not None and max(abs(a - b) for a, b in zip(row, printed)) < 6e-5,
                   f"{name}: {ch} OD {row} differs from `scalestain stains` {printed}")
        if ch in RUIFROK:
            fail.check(max(abs(a - b) for a, b in zip(row, unit(RUIFROK[ch]))) < 2e-3,
                       f"{name}: {ch} OD {row} is not Ruifrok's {RUIFROK[ch]}")
    fail.check(int(block.get(0x04, -1)) == 1, f"{name}: target channel {block.get(0x04)}, dab is 1")
    fail.check(float(block.get(0x05, -1)) == GATE_FLOOR and float(block.get(0x06, -1)) == OD_FULL,
               f"{name}: OD range {block.get(0x05)}..{block.get(0x06)}, asked {GATE_FLOOR}..{OD_FULL}")
    fail.check(block.get(0x0C) == "median" and int(block.get(0x0D, -1)) == GATE_SIZE and
               float(block.get(0x0E, -1)) == OD_BACKGROUND,
               f"{name}: gate {block.get(0x0C)} {block.get(0x0D)} {block.get(0x0E)}, asked median {GATE_SIZE} "
               f"{OD_BACKGROUND}")
    fail.check(int(block.get(0x07, -1)) == source_index, f"{name}: start level {block.get(0x07)}, not {source_index}")
    spacing = [float(x) for x in lib.as_list(block.get(0x08, []))]
    fail.check(len(spacing) == 2 and all(abs(a - b) <= 1e-9 for a, b in zip(spacing, source_spacing)),
               f"{name}: start spacing {spacing}, source level {source_spacing}")
    nominal = nominal_magnification(source_spacing[1])
    fail.check(0x09 in block and abs(float(block[0x09]) - nominal) < 1e-9,
               f"{name}: nominal magnification {block.get(0x09)}, expected {nominal:g}")
    label = str(block.get(0x0B, ""))
    fail.check(label == f"{nominal:g}x", f"{name}: sensitivity label {label!r}, expected {nominal:g}x")
    fail.check(str(block.get(0x0A, "")) != "", f"{name}: no software version")
    return label


def main():
    args = lib.parse_args()
    lib.require_modules()
    inputs = [("w2d_raw", [os.path.join(args.data, "dicom", "w2d_raw.dicom")])]
    cmu = os.path.join(args.shared, "cmu1_small_region_series")
    if os.path.isdir(cmu):
        inputs.append(("cmu1_series", [cmu]))
    else:
        print(f"note: {cmu} absent, only the one-level input is checked")
    stains = lib.stain_preset_rows(args.cli)
    fail = lib.Failures()
    fail.check(set(stains) == {"hematoxylin", "dab", "residual"}, f"`scalestain stains` H-DAB rows: {stains}")

    for label, paths in inputs:
        out = os.path.join(args.work, label)
        lib.convert(args.cli, paths, out, "--od-background", str(OD_BACKGROUND), "--od-full", str(OD_FULL),
                    "--gate-size", str(GATE_SIZE), "--gate-floor", str(GATE_FLOOR))
        import pydicom
        source_files = [f for p in paths for f in (lib.dicom_files(p) if os.path.isdir(p) else [p])]
        source = [pydicom.dcmread(f, stop_before_pixels=True) for f in source_files]
        source_levels = lib.group_levels(source)
        source_uids = {str(d.SOPInstanceUID): str(d.SOPClassUID) for d in source}
        study = {str(d.StudyInstanceUID) for d in source}
        fail.check(len(study) == 1, f"{label}: source has studies {study}")
        by_size = {(int(lv[0].TotalPixelMatrixColumns), int(lv[0].TotalPixelMatrixRows)): lv[0]
                   for lv in source_levels}
        source_series = str(source[0].SeriesInstanceUID)

        derived = {}
        for folder in sorted(os.listdir(os.path.join(out, source_series))):
            files = lib.dicom_files(os.path.join(out, source_series, folder))
            derived[folder] = lib.group_levels([pydicom.dcmread(f, stop_before_pixels=True) for f in files])
        fail.check(len(derived) > 0, f"{label}: nothing under {out}/{source_series}")
        series_uids = set()
        labels = []
        for folder, levels in derived.items():
            name = f"{label} {folder}"
            start = levels[0][0]
            # The first level is half the start level (left out by default), whose source level the private
            # block names; check_block checks that name against the size found here.
            size = (int(start.TotalPixelMatrixColumns), int(start.TotalPixelMatrixRows))
            halves = [i for i, lv in enumerate(source_levels)
                      if ((int(lv[0].TotalPixelMatrixColumns) + 1) // 2, (int(lv[0].TotalPixelMatrixRows) + 1) // 2) == size]
            if not fail.check(len(halves) == 1, f"{name}: first level {size} is half of source levels {halves}"):
                continue
            index = halves[0]
            source_spacing = spacing_of(source_levels[index][0])
            start_source = source_levels[index][0]
            start_for = str(start_source.FrameOfReferenceUID)
            extent = ([float(start_source.ImagedVolumeHeight), float(start_source.ImagedVolumeWidth)]
                      if "ImagedVolumeWidth" in start_source else
                      [int(start_source.TotalPixelMatrixRows) * source_spacing[0],
                       int(start_source.TotalPixelMatrixColumns) * source_spacing[1]])
            pyramid_label = check_block(fail, name, start, stains, index, source_spacing)
            labels.append(pyramid_label)
            fail.check(folder == f"sensitivity-{pyramid_label}", f"{name}: folder for label {pyramid_label}")
            for k, lv in enumerate(levels):
                for ds in lv:
                    where = f"{name} level {k} {ds.SOPInstanceUID}"
                    block = lib.private_block(ds)
                    fail.check(block is not None and block == lib.private_block(start),
                               f"{where}: private block differs from the start level's")
                    fail.check(str(ds.StudyInstanceUID) in study, f"{where}: study {ds.StudyInstanceUID}")
                    fail.check(str(ds.FrameOfReferenceUID) == start_for,
                               f"{where}: frame of reference {ds.FrameOfReferenceUID}, source start level {start_for}")
                    refs = ds.get("SourceImageSequence", [])
                    for ref in refs:
                        uid = str(ref.ReferencedSOPInstanceUID)
                        fail.check(source_uids.get(uid) == str(ref.ReferencedSOPClassUID),
                                   f"{where}: Source Image Sequence names {uid}, not a source instance")
                    named = sorted(str(ref.ReferencedSOPInstanceUID) for ref in refs)
                    deconvolved = sorted(str(d.SOPInstanceUID) for d in source_levels[index])
                    fail.check(named == deconvolved, f"{where}: Source Image Sequence names {named}, "
                                                     f"the start level's instances are {deconvolved}")
                    size = (int(ds.TotalPixelMatrixColumns), int(ds.TotalPixelMatrixRows))
                    want = (spacing_of(by_size[size]) if size in by_size else
                            [extent[0] / size[1], extent[1] / size[0]])
                    got = spacing_of(ds)
                    fail.check(all(abs(a - b) <= 1e-6 * b for a, b in zip(got, want)),
                               f"{where}: Pixel Spacing {got}, expected {want}")
                    desc = str(ds.get("SeriesDescription", ""))
                    fail.check(desc == f"Scale Stain DAB, sensitivity {pyramid_label}",
                               f"{where}: Series Description {desc!r}, "
                               f"expected 'Scale Stain DAB, sensitivity {pyramid_label}'")
                    series_uids.add(str(ds.SeriesInstanceUID))
                    fail.check(str(ds.SeriesInstanceUID) != source_series, f"{where}: reuses the source series UID")
        fail.check(len(series_uids) == len(derived), f"{label}: {len(series_uids)} series UIDs for {len(derived)} pyramids")

        info = lib.run_cli(args.cli, "info", out).stdout
        for pyramid_label in labels:
            line = f"Scale Stain: stain H-DAB, target channel dab, sensitivity {pyramid_label} "
            fail.check(line in info, f"{label}: `scalestain info` lacks {line!r}:\n{info}")
        asked = (f"od {GATE_FLOOR:g} -> 0 .. {OD_FULL:g} -> 255, gate median {GATE_SIZE}x{GATE_SIZE}: kept where "
                 f"the median reaches {GATE_FLOOR:g} or the pixel {OD_BACKGROUND:g}")
        fail.check(asked in info, f"{label}: `scalestain info` does not print the mapping asked ({asked})")
        print(f"{label}: {len(derived)} pyramids {labels} checked")
    fail.finish()


if __name__ == "__main__":
    main()
