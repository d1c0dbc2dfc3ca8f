"""R1 (100 % sensitivity) end to end, on a synthetic slide with known DAB objects.

`scalestain synth` writes a 2048x1536 H-DAB slide as a DICOM WSI series plus ground_truth.json
(dab_objects with id, x, y, radius, peak_concentration, in base-level pixels). After `scalestain convert`, for every
sensitivity (derived pyramid, written with --keep-start-level) and every ground-truth object whose centre pixel on the derived start level
is > 0, the pixel covering it on every lower level, down to the overview, is >= that value: stain visible
at the start level is never lost. At the base sensitivity every object of peak concentration >= twice the
background cut-off is > 0 at its centre. The same slide written TILED_SPARSE (--sparse) gives identical derived
pixels. Skipped while the CLI has no synth command.
"""
import json
import math
import os
import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scalestain_testlib as lib  # noqa: E402

WIDTH, HEIGHT, SEED, DENSITY = 2048, 1536, 11, 60
MIN_VISIBLE_OBJECTS = 10


def ground_truth(folder):
    path = os.path.join(folder, "ground_truth.json")
    with open(path) as f:
        data = json.load(f)
    objects = data["dab_objects"]
    keys = ("id", "x", "y", "radius", "peak_concentration")
    incomplete = [o for o in objects if not all(k in o for k in keys)]
    if incomplete or len(objects) != data.get("dab_object_count", len(objects)):
        print(f"FAIL: {path}: {len(incomplete)} objects lack one of {keys}, "
              f"{len(objects)} listed of dab_object_count {data.get('dab_object_count')}")
        sys.exit(1)
    return objects


def synth(cli, out, *extra):
    lib.fresh_dir(out)
    lib.run_cli(cli, "synth", "--out", out, "--width", str(WIDTH), "--height", str(HEIGHT), "--seed", str(SEED),
                "--density", str(DENSITY), *extra)
    return out


def main():
    args = lib.parse_args()
    lib.require_modules()
    lib.require_command(args.cli, "synth")
    import numpy as np
    fail = lib.Failures()

    full_slide = synth(args.cli, os.path.join(args.work, "slide-full"))
    sparse_slide = synth(args.cli, os.path.join(args.work, "slide-sparse"), "--sparse")
    objects = ground_truth(full_slide)
    fail.check(len(objects) > 0, "ground_truth.json lists no object")
    import pydicom
    organisations = {str(pydicom.dcmread(f, stop_before_pixels=True).get("DimensionOrganizationType", ""))
                     for f in lib.dicom_files(sparse_slide) if f.endswith(".dcm")}
    fail.check(organisations == {"TILED_SPARSE"}, f"synth --sparse wrote {organisations}, not TILED_SPARSE")

    results = {}
    od_background = None
    for label, slide in (("TILED_FULL", full_slide), ("TILED_SPARSE", sparse_slide)):
        out = os.path.join(args.work, f"derived-{label}")
        lib.convert(args.cli, [slide], out, "--keep-start-level", codec=lib.native_lossless_codecs(args.cli)[-1])
        pyramids = lib.derived_pyramids(out)
        fail.check(len(pyramids) > 0, f"{label}: no derived pyramid")
        results[label] = {name: [lib.assemble(lv)[0] for lv in levels] for name, levels in pyramids.items()}
        if pyramids:  # the default cut-off, as the conversion recorded it (private block, dicom/PRIVATE_TAGS.md)
            od_background = float(lib.private_block(next(iter(pyramids.values()))[0][0])[0x05])

    base_width = WIDTH
    for name, maps in results["TILED_FULL"].items():
        start = maps[0]
        factor = 2 ** round(math.log2(base_width / start.shape[1]))
        visible = 0
        for o in objects:
            x, y = int(o["x"]) // factor, int(o["y"]) // factor
            if not (0 <= y < start.shape[0] and 0 <= x < start.shape[1]):
                fail.check(False, f"{name}: object {o['id']} at ({o['x']}, {o['y']}) lies outside the start level")
                continue
            value = int(start[y, x])
            if value == 0:
                continue
            visible += 1
            for k in range(1, len(maps)):
                covering = int(maps[k][y >> k, x >> k])
                if not fail.check(covering >= value, f"{name}: object {o['id']} has {value} at the start level "
                                                     f"but {covering} on level {k} (R1)"):
                    break
        print(f"{name}: {visible} of {len(objects)} objects visible at the start level "
              f"(1/{factor} of the base), {len(maps)} levels, overview {maps[-1].shape[1]}x{maps[-1].shape[0]}")
        if factor == 1:
            # At the base, every object at least twice as strong as the background cut-off shows.
            strong = [o for o in objects if float(o["peak_concentration"]) >= 2 * od_background]
            missed = [o["id"] for o in strong if start[int(o["y"]), int(o["x"])] == 0]
            fail.check(len(strong) >= MIN_VISIBLE_OBJECTS and not missed,
                       f"{name}: {len(missed)} of {len(strong)} objects of peak >= {2 * od_background} are 0 at "
                       f"their centre on the base level: {missed[:10]}")

    full, sparse = results["TILED_FULL"], results["TILED_SPARSE"]
    fail.check(sorted(full) == sorted(sparse), f"pyramids differ: {sorted(full)} vs {sorted(sparse)}")
    for name in sorted(set(full) & set(sparse)):
        same = len(full[name]) == len(sparse[name]) and all(
            a.shape == b.shape and np.array_equal(a, b) for a, b in zip(full[name], sparse[name]))
        fail.check(same, f"{name}: TILED_FULL and TILED_SPARSE sources give different derived pixels")
    fail.finish()


if __name__ == "__main__":
    main()
