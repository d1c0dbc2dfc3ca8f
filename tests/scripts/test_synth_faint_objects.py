#!/usr/bin/env python3
"""Every weakly stained object of a synthetic slide appears in every level of its Scale Stain pyramid, for
H-DAB and for the other presets' target stains drawn at their colours.

`scalestain synth --dab-strength 0.14,0.22 --dab-radius 5,15` draws a population of faint objects only (peak
OD 0.14-0.22 of the target stain: with the ramp of their outer 35 %, mean OD from about 0.11, inside the faint
range of weakly positive Ki-67 nuclei, 0.10-0.22; below a peak of 0.14 the smallest of them, a minor radius
under 4 px, can fall short of the 3x3 majority above the gate's floor of 0.09); 2.5-7.5 um in radius) over a counterstain, JPEG-compressed as a scanner
delivers them; ground_truth.json lists them. `--stain-od` and `--counterstain-od` draw another preset's
target stain and counterstain with the vectors `scalestain stains` prints. After `scalestain convert
--keep-start-level` with the default mapping, at the base sensitivity the pixel covering each object's centre
is non-zero on every level down to the overview, and at most 1 % of the slide farther than 8 px from any
object is non-zero (no haze). With --gate none (the fixed 0.17 cut-off) H-DAB loses objects, so the check
can fail.
"""
import json
import math
import os
import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scalestain_testlib as lib  # noqa: E402

WIDTH, HEIGHT, SEED, DENSITY = 2048, 1024, 5, 80
STRENGTH = "0.14,0.22"
# Nuclei, not specks: a 3x3 median keeps what is at least 2 px thick above the floor, and an object's OD ramps
# down over its outer 35 %; of objects of radius 3 px (1.5 um at the synthetic 0.25 um/px) and peak 0.12-0.17
# OD, 1 to 3 in 116 are lost.
RADIUS = "5,15"
MIN_OBJECTS = 30
MAX_FAR = 0.01
FAR_PX = 8
# preset, target channel, counterstain channel
CASES = [
    ("H-DAB", "dab", "hematoxylin"),
    ("H-AEC", "aec", "hematoxylin"),
    ("FastRed-FastBlue-DAB", "fast-red", "fast-blue"),
    ("Giemsa", "eosin", "methyl-blue"),
    ("Ziehl-Neelsen", "carbol-fuchsin", "methylene-blue"),
]


def vector(row):
    return ",".join(f"{v:.4f}" for v in row)


def base_pyramid(out):
    for levels in lib.derived_pyramids(out).values():
        maps = [lib.assemble(lv)[0] for lv in levels]
        if maps[0].shape == (HEIGHT, WIDTH):
            return maps
    lib.fail(f"no derived pyramid of {out} starts at the base level")


def appearing(maps, objects):
    """The objects whose centre is non-zero on every level."""
    return [o for o in objects
            if all(m[min(o["y"] >> k, m.shape[0] - 1), min(o["x"] >> k, m.shape[1] - 1)] > 0
                   for k, m in enumerate(maps))]


def far_field_nonzero(start, objects):
    import numpy as np
    near = np.zeros(start.shape, bool)
    for o in objects:
        r = int(math.ceil(o["radius"])) + FAR_PX
        y0, y1, x0, x1 = max(0, o["y"] - r), min(HEIGHT, o["y"] + r + 1), max(0, o["x"] - r), min(WIDTH, o["x"] + r + 1)
        yy, xx = np.mgrid[y0:y1, x0:x1]
        near[y0:y1, x0:x1] |= (yy - o["y"]) ** 2 + (xx - o["x"]) ** 2 <= r * r
    return float((start[~near] > 0).mean())


def main():
    args = lib.parse_args()
    lib.require_modules()
    try:
        import numpy  # noqa: F401
        from scipy import ndimage  # noqa: F401
    except ImportError as e:
        lib.fail(f"numpy or scipy missing ({e}); install python3-scipy")
    lib.require_command(args.cli, "synth")
    fail = lib.Failures()
    for preset, channel, counterstain in CASES:
        rows = lib.stain_preset_rows(args.cli, preset)
        slide = lib.fresh_dir(os.path.join(args.work, preset, "slide"))
        lib.run_cli(args.cli, "synth", "--out", slide, "--width", str(WIDTH), "--height", str(HEIGHT), "--seed",
                    str(SEED), "--density", str(DENSITY), "--dab-strength", STRENGTH, "--dab-radius", RADIUS, "--stain-od",
                    vector(rows[channel]), "--counterstain-od", vector(rows[counterstain]))
        with open(os.path.join(slide, "ground_truth.json")) as f:
            objects = json.load(f)["dab_objects"]
        fail.check(len(objects) >= MIN_OBJECTS, f"{preset}: only {len(objects)} faint objects drawn")
        low, high = (float(v) for v in STRENGTH.split(","))
        fail.check(all(low - 1e-6 <= o["peak_concentration"] <= high + 1e-6 for o in objects),
                   f"{preset}: an object outside the asked strength {STRENGTH}")

        def pyramid(*extra):
            out = os.path.join(args.work, preset, "out")
            lib.run_cli(args.cli, "convert", "--stain", preset, "--channel", channel, "--codec", "uncompressed",
                        "--quiet", "--keep-start-level", "--out", lib.fresh_dir(out), *extra, slide)
            return base_pyramid(out)

        maps = pyramid()
        seen = appearing(maps, objects)
        far = far_field_nonzero(maps[0], objects)
        print(f"{preset} ({channel} over {counterstain}): {len(seen)} of {len(objects)} faint objects on all "
              f"{len(maps)} levels; {100 * far:.2f} % of the far field non-zero")
        missing = [o["id"] for o in objects if o not in seen]
        fail.check(not missing, f"{preset}: faint objects {missing[:10]} vanish on some level")
        fail.check(far <= MAX_FAR, f"{preset}: {100 * far:.2f} % of the far field non-zero (haze)")
        if preset == "H-DAB":
            old = appearing(pyramid("--gate", "none"), objects)
            print(f"{preset} --gate none: {len(old)} of {len(objects)}")
            fail.check(len(old) < len(objects), f"{preset}: the fixed cut-off keeps every object too: proves nothing")
    fail.finish()


if __name__ == "__main__":
    main()
