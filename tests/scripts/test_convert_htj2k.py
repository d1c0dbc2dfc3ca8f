"""HTJ2K in and out of `scalestain`, checked with OpenJPH's own decoder (ojph_expand) and pydicom:
  - `synth --codec htj2k` writes a source whose frames (HTJ2K Lossless, 1.2.840.10008.1.2.4.201) decode to
    the same pixels as those of `synth --codec j2k` with the same seed, decoded by pillow (OpenJPEG);
  - `convert --codec htj2k` of that HTJ2K source writes every derived instance in HTJ2K Lossless, and each
    pyramid passes the checks of test_convert_roundtrip (importance map of the source pixels as decoded by
    ojph_expand, max-pool levels) and equals, level by level, the JPEG 2000 conversion of the JPEG 2000 source;
  - with --carrier parametric-map, the Parametric Maps are HTJ2K Lossless of 16 bits whose values equal the
    WSI levels' pixels.
"""
import glob
import os
import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scalestain_testlib as lib  # noqa: E402

HTJ2K_LOSSLESS = "1.2.840.10008.1.2.4.201"


def main():
    args = lib.parse_args()
    lib.require_modules()
    lib.require_tool("ojph_expand", "openjph-tools")
    import numpy as np
    import pydicom
    fail = lib.Failures()

    sources = {}
    for codec in ("htj2k", "j2k"):
        folder = lib.fresh_dir(os.path.join(args.work, f"source-{codec}"))
        lib.run_cli(args.cli, "synth", "--out", folder, "--width", "1500", "--height", "1100", "--tile", "256",
                    "--seed", "4", "--codec", codec)
        sources[codec] = folder
    for path in lib.dicom_files(sources["htj2k"]):
        syntax = str(pydicom.dcmread(path, stop_before_pixels=True).file_meta.TransferSyntaxUID)
        fail.check(syntax == HTJ2K_LOSSLESS, f"{path}: source written in {syntax}")
    levels = {codec: lib.source_levels([folder]) for codec, folder in sources.items()}
    fail.check(len(levels["htj2k"]) == len(levels["j2k"]) > 1, "the two sources differ in their levels")
    for i, (a, b) in enumerate(zip(levels["htj2k"], levels["j2k"])):
        fail.check(np.array_equal(lib.assemble(a)[0], lib.assemble(b)[0]),
                   f"source level {i}: the HTJ2K frames do not decode to the JPEG 2000 frames' pixels")

    out = {}
    for codec in ("htj2k", "j2k"):
        out[codec] = os.path.join(args.work, f"derived-{codec}")
        lib.convert(args.cli, [sources[codec]], out[codec], codec=codec)
    for path in lib.dicom_files(out["htj2k"]):
        syntax = str(pydicom.dcmread(path, stop_before_pixels=True).file_meta.TransferSyntaxUID)
        fail.check(syntax == HTJ2K_LOSSLESS, f"{path}: derived instance written in {syntax}")
    pyramids = lib.derived_pyramids(out["htj2k"])
    reference = lib.derived_pyramids(out["j2k"])
    fail.check(len(pyramids) > 0 and sorted(pyramids) == sorted(reference),
               f"pyramids {sorted(pyramids)} from HTJ2K, {sorted(reference)} from JPEG 2000")
    for folder, derived in pyramids.items():
        lib.check_derived_pyramid(fail, f"htj2k {folder}", derived, levels["htj2k"])
        for i, (a, b) in enumerate(zip(derived, reference.get(folder, []))):
            fail.check(np.array_equal(lib.assemble(a)[0], lib.assemble(b)[0]),
                       f"{folder} level {i}: the HTJ2K map differs from the JPEG 2000 one")
    # The Parametric Map carrier in HTJ2K: 16-bit words (precision 16) equal to the WSI levels' pixels.
    carrier = os.path.join(args.work, "derived-htj2k-parametric-map")
    lib.convert(args.cli, [sources["htj2k"]], carrier, "--carrier", "parametric-map", codec="htj2k")
    maps = 0
    for folder, derived in lib.derived_pyramids(carrier).items():
        pm_folders = glob.glob(os.path.join(carrier, "*", "parametric-map-" + folder[len("sensitivity-"):]))
        files = lib.dicom_files(pm_folders[0]) if pm_folders else []
        pm_levels = lib.group_levels(lib.read_instances(files))
        fail.check(len(pm_levels) == len(derived), f"{folder}: {len(pm_levels)} map levels, {len(derived)} WSI")
        for i, (pm, wsi) in enumerate(zip(pm_levels, derived)):
            fail.check(str(pm[0].file_meta.TransferSyntaxUID) == HTJ2K_LOSSLESS and int(pm[0].BitsStored) == 16,
                       f"{folder} map level {i}: {pm[0].file_meta.TransferSyntaxUID}, {pm[0].BitsStored} bits")
            fail.check(np.array_equal(lib.assemble(pm)[0], lib.assemble(wsi)[0]),
                       f"{folder} map level {i}: differs from the WSI level")
            maps += 1
    fail.check(maps > 0, "no Parametric Map level checked")
    print(f"{len(pyramids)} pyramids and {maps} Parametric Map levels checked")
    fail.finish()


if __name__ == "__main__":
    main()
