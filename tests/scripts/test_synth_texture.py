"""`scalestain synth --texture`: a slide of real tissue texture for benchmarks, checked with pillow and numpy.

tests/data/skimage_ihc.png (a real H-DAB IHC image, 512 x 512) is tiled over a 1300 x 900 slide (256 px tiles)
mirrored at every edge, so that no seam shows. Checked:
- uncompressed: the base level is, pixel for pixel, the image tiled here with numpy (np.pad mode
  "symmetric"), and level 1 is its round-half-up 2x2 mean (the pyramid is the synthetic slide's);
- the ground truth lists no DAB objects (the texture's own stain is the content);
- JPEG at quality 95 (the benchmark's setting) takes 0.5-1.2 bytes per base pixel over all levels, as real
  scans do (0.5-1 at the base);
- --texture with a DAB object density, or with --sparse, is refused with a message and exit code 64.
"""
import glob
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scalestain_testlib as lib  # noqa: E402

WIDTH, HEIGHT, TILE = 1300, 900, 256


def synth(cli, out, *extra):
    lib.fresh_dir(out)
    lib.run_cli(cli, "synth", "--out", out, "--width", str(WIDTH), "--height", str(HEIGHT), "--tile", str(TILE),
                *extra)
    return out


def bytes_per_pixel(folder):
    return sum(os.path.getsize(f) for f in glob.glob(os.path.join(folder, "*.dcm"))) / (WIDTH * HEIGHT)


def main():
    args = lib.parse_args()
    lib.require_modules()
    import numpy as np
    from PIL import Image
    lib.require_command(args.cli, "synth")
    fail = lib.Failures()
    texture_path = os.path.join(args.data, "skimage_ihc.png")
    texture = np.asarray(Image.open(texture_path).convert("RGB"))
    th, tw = texture.shape[:2]
    expected = np.pad(texture, ((0, HEIGHT - th), (0, WIDTH - tw), (0, 0)), mode="symmetric")

    raw = synth(args.cli, os.path.join(args.work, "raw"), "--texture", texture_path, "--codec", "uncompressed")
    levels = lib.source_levels([raw])
    base = lib.assemble(levels[0])[0]
    fail.check(base.shape == expected.shape, f"base level {base.shape}, expected {expected.shape}")
    if base.shape == expected.shape:
        diff = np.argwhere(np.any(base != expected, axis=2))
        fail.check(len(diff) == 0, f"{len(diff)} base pixels differ from the mirrored texture, first at {diff[:3]}")
        a = expected.astype(np.uint32)
        a = np.pad(a, ((0, a.shape[0] % 2), (0, a.shape[1] % 2), (0, 0)), mode="edge")  # odd edges: the pixels there
        h2, w2 = (HEIGHT + 1) // 2, (WIDTH + 1) // 2
        counts = np.full((h2, w2, 1), 4, np.uint32)
        if HEIGHT % 2:
            counts[-1] //= 2
        if WIDTH % 2:
            counts[:, -1] //= 2
        sums = np.zeros((h2, w2, 3), np.uint32)
        for dy in (0, 1):
            for dx in (0, 1):
                part = expected.astype(np.uint32)[dy::2, dx::2]
                sums[:part.shape[0], :part.shape[1]] += part
        mean = ((sums + counts // 2) // counts).astype(np.uint8)
        level1 = lib.assemble(levels[1])[0]
        bad = int(np.count_nonzero(np.any(level1 != mean, axis=2)))
        fail.check(bad == 0, f"level 1: {bad} pixels are not the round-half-up 2x2 mean of the base")
    with open(os.path.join(raw, "ground_truth.json")) as f:
        truth = json.load(f)
    fail.check(truth.get("dab_objects") == [], f"ground truth lists {len(truth.get('dab_objects') or [])} objects")

    jpeg = synth(args.cli, os.path.join(args.work, "jpeg"), "--texture", texture_path, "--quality", "95")
    tissue_bpp = bytes_per_pixel(jpeg)
    print(f"JPEG Q95: the tissue texture slide takes {tissue_bpp:.2f} bytes per base pixel")
    fail.check(0.5 <= tissue_bpp <= 1.2, f"the tissue texture slide takes {tissue_bpp:.2f} bytes per pixel")

    for extra in (["--density", "5"], ["--sparse"]):
        r = lib.run_cli(args.cli, "synth", "--out", os.path.join(args.work, "refused"), "--width", "600",
                        "--height", "400", "--texture", texture_path, *extra, expect_ok=False)
        fail.check(r.returncode == 64 and "texture" in r.stderr,
                   f"--texture {' '.join(extra)} exited {r.returncode}: {r.stderr.strip()}")
    fail.finish()
    print("all checks passed")


if __name__ == "__main__":
    main()
