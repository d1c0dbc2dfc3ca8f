#!/usr/bin/env python3
"""Weakly stained cells are kept in the importance map (R1) and the counterstain's noise is not (the default
median gate), on real H-DAB images, against scikit-image's own colour deconvolution.

The reference is independent of the code under test: skimage.color.rgb2hed (its DAB channel, the third, times
6 is the DAB optical density in log10 units). Objects are the connected regions of the 5x5 median of that OD
at >= 0.10 with >= 80 px; an object is faint when its mean OD is in [0.10, 0.22), strong above; it is kept
when at least half its pixels are non-zero in the map. The far field is every pixel more than 8 px from any
object; the overview is the 1/16 level (16x16 block maxima: what max-subsampling four times gives).

Required with the default mapping (LIMITS, per image):
  - faint objects kept: at least the share given, where the old fixed cut-off (--gate none) keeps less
    (on the Ki-67 scan none at all), so the check can fail; strong objects >= 95 %;
  - far field non-zero at most the share given, and below that of a plain cut-off at the gate's floor
    (--gate none --od-background FLOOR): the gate, not the lower floor alone, keeps the noise out;
  - overview non-zero <= 2x the share of 16x16 blocks that hold an object.
The Ki-67 limits are the issue's: faint >= 80 %, far field <= 1 %. They hold because the H-DAB preset
completes its third vector by the cross product, as scikit-image does: with the squares rule (ImageJ's
plugin) a weakly positive nucleus' DAB concentration came out about half the reference's, and no floor
kept more than 56 of 103 faint nuclei without tripling the far field. The far field of skimage_ihc.png (FHL2, a cytoplasmic stain)
holds tan cytoplasm below the object threshold, hence its looser limit.
Images:
  - the Ki-67 scan tests/data/ihc/qupath_OS-2-ndpi.ome.tif made DICOM by OrthancWSIDicomizer, its colour as
    pydicom decodes it, mapped by `scalestain convert --keep-start-level` (the streamed, tiled path);
  - tests/data/skimage_ihc.png, mapped by `scalestain deconvolve` (the whole-image path).
"""
import os
import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scalestain_testlib as lib  # noqa: E402

# The measures and their definitions are scalestain_testlib's (shared with test_stain_estimation.py).
reference_od, measure = lib.reference_od, lib.measure
MIN_STRONG_KEPT, MAX_OVERVIEW_RATIO = lib.MIN_STRONG_KEPT, lib.MAX_OVERVIEW_RATIO
# Per image: the least faint share kept, the most far-field share non-zero, the least faint objects to judge by.
LIMITS = {
    "Ki-67 qupath_OS-2-ndpi": {"faint": 0.80, "far": 0.01, "faint_objects": 50},
    "skimage_ihc.png": {"faint": 1.0, "far": 0.04, "faint_objects": 3},
}


def check_image(fail, name, mapper, od, floor):
    limits = LIMITS[name]
    gated = measure(f"{name}, default", mapper(), od)
    old = measure(f"{name}, --gate none (the fixed od_background cut-off)", mapper("--gate", "none"), od)
    plain = measure(f"{name}, --gate none --od-background {floor:g} (a plain cut-off at the floor)",
                    mapper("--gate", "none", "--od-background", f"{floor:g}"), od)
    fail.check(gated["faint"] >= limits["faint_objects"], f"{name}: only {gated['faint']} faint objects to judge by")
    fail.check(gated["faint_share"] >= limits["faint"],
               f"{name}: {gated['faint_kept']} of {gated['faint']} faint objects kept, below {limits['faint']:.0%}")
    fail.check(old["faint_share"] < min(limits["faint"], gated["faint_share"]),
               f"{name}: the fixed cut-off keeps as many faint objects: the check proves nothing")
    fail.check(gated["strong_share"] >= MIN_STRONG_KEPT,
               f"{name}: {gated['strong_kept']} of {gated['strong']} strong objects kept")
    fail.check(gated["far"] <= limits["far"], f"{name}: far field {gated['far']:.2%} non-zero, over {limits['far']:.0%}")
    fail.check(gated["far"] < plain["far"],
               f"{name}: the gate leaves as much far-field noise ({gated['far']:.2%}) as a plain cut-off at its floor")
    fail.check(gated["overview"] <= MAX_OVERVIEW_RATIO * gated["objects_overview"],
               f"{name}: the overview is {gated['overview']:.1%} non-zero, over {MAX_OVERVIEW_RATIO}x the objects' "
               f"{gated['objects_overview']:.1%}")


def main():
    args = lib.parse_args()
    lib.require_modules()
    try:
        import pydicom
        import skimage.color  # noqa: F401
        import skimage.io
        from scipy import ndimage  # noqa: F401
    except ImportError as e:
        lib.fail(f"scikit-image or scipy missing ({e}); install python3-skimage")
    fail = lib.Failures()

    # The gate's floor, from the private block of a conversion with the defaults.
    probe = os.path.join(args.work, "defaults")
    lib.convert(args.cli, [os.path.join(args.data, "dicom", "w2d_raw.dicom")], probe)
    derived = [f for f in lib.dicom_files(probe) if f.endswith(".dcm")]
    block = lib.private_block(pydicom.dcmread(derived[0], stop_before_pixels=True)) if derived else None
    if not fail.check(block is not None and block.get(0x0C) == "median", f"no median gate recorded in {derived[:1]}"):
        fail.finish()
    floor = float(block[0x05])

    png = os.path.join(args.data, "skimage_ihc.png")
    rgb = skimage.io.imread(png)[..., :3]

    def png_map(*extra):
        out = os.path.join(lib.fresh_dir(os.path.join(args.work, "png")), "map.png")
        lib.run_cli(args.cli, "deconvolve", "--stain", "H-DAB", "--channel", "dab", *extra, png, out)
        return skimage.io.imread(out)

    check_image(fail, "skimage_ihc.png", png_map, reference_od(rgb), floor)

    folder = lib.ki67_scan_dicom(fail, args)
    base = lib.assemble(lib.source_levels([folder])[0])[0]

    def ki67_map(*extra):
        out = os.path.join(args.work, "ki67-map")
        lib.convert(args.cli, [folder], out, "--keep-start-level", *extra)
        # The pyramid of the base level: its start level has the source's size.
        for levels in lib.derived_pyramids(out).values():
            start = lib.assemble(levels[0])[0]
            if start.shape == base.shape[:2]:
                return start
        lib.fail(f"no derived pyramid starts at the base level's {base.shape[:2]}")

    check_image(fail, "Ki-67 qupath_OS-2-ndpi", ki67_map, reference_od(base), floor)
    fail.finish()


if __name__ == "__main__":
    main()
