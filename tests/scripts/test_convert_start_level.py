#!/usr/bin/env python3
"""Each pyramid's start level: `convert` leaves it out by default, so each derived series starts at its first
max-subsampled level, and those levels are exactly the ones that `--keep-start-level` writes below the start
level (same pixels, sizes and spacing); both are valid per dciodvfy.

Pixels are decoded with pydicom (uncompressed frames) and compared as numpy arrays."""
import os

import scalestain_testlib as lib


def main():
    args = lib.parse_args()
    lib.require_modules()
    import numpy as np

    source = os.path.join(args.data, "dicom", "w2d_raw.dicom")
    if not os.path.exists(source):
        lib.fail(f"{source} is absent")
    full_out = os.path.join(args.work, "full")
    omit_out = os.path.join(args.work, "omit")
    lib.convert(args.cli, [source], full_out, "--keep-start-level", "--content-datetime", "20260101120000")
    lib.convert(args.cli, [source], omit_out, "--content-datetime", "20260101120000")
    full = lib.derived_pyramids(full_out)
    omit = lib.derived_pyramids(omit_out)
    fail = lib.Failures()
    fail.check(full and sorted(full) == sorted(omit), f"pyramids differ: {sorted(full)} vs {sorted(omit)}")
    for name in sorted(full):
        levels_full, levels_omit = full[name], omit.get(name, [])
        fail.check(len(levels_omit) == len(levels_full) - 1,
                   f"{name}: {len(levels_omit)} levels without the start level, {len(levels_full)} with it")
        for k, (a, b) in enumerate(zip(levels_full[1:], levels_omit), start=1):
            pa, pb = lib.assemble(a)[0], lib.assemble(b)[0]
            fail.check(pa.shape == pb.shape and np.array_equal(pa, pb),
                       f"{name} level {k}: pixels differ from the full series' level {k}")
            fail.check([float(v) for v in a[0].SharedFunctionalGroupsSequence[0].PixelMeasuresSequence[0].PixelSpacing]
                       == [float(v) for v in b[0].SharedFunctionalGroupsSequence[0].PixelMeasuresSequence[0].PixelSpacing],
                       f"{name} level {k}: pixel spacing differs")
        if levels_omit:
            first = levels_omit[0][0]
            fail.check(list(first.ImageType)[3] == "RESAMPLED",
                       f"{name}: the first level left is not RESAMPLED: {list(first.ImageType)}")
    for path in lib.dicom_files(omit_out) + lib.dicom_files(full_out):
        errors = lib.dciodvfy_errors(path)
        fail.check(not errors, f"dciodvfy on {path}: {errors}")
    fail.finish()


if __name__ == "__main__":
    main()
