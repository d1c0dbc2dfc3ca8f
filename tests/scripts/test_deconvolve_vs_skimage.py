"""The DAB importance map of `scalestain deconvolve` against scikit-image's colour deconvolution.

On the real H-DAB IHC image skimage_ihc.png, the 16x16 block means of the CLI's map and of
skimage.color.separate_stains(rgb, hdx_from_rgb)[..., 1] must rank the blocks alike (Spearman >= 0.98),
at most 10 % of the map may be saturated at 255, and white glass must map to 0. The two differ by design in
the completed third vector (squares rule vs cross product) and in the clamping, not in the rank order of
stain density that the pyramid must keep (R2).
"""
import os
import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scalestain_testlib as lib  # noqa: E402

MIN_SPEARMAN = 0.98
MAX_SATURATED = 0.10
BLOCK = 16


def block_means(a, block):
    h, w = a.shape[0] // block * block, a.shape[1] // block * block
    a = a[:h, :w].astype(float)
    return a.reshape(h // block, block, w // block, block).mean(axis=(1, 3)).ravel()


def deconvolve(cli, src, dst):
    lib.run_cli(cli, "deconvolve", "--stain", "H-DAB", "--channel", "dab", src, dst)


def main():
    args = lib.parse_args()

    try:
        import numpy as np
        import skimage.color
        import skimage.io
        from scipy.stats import spearmanr
    except ImportError as e:
        lib.fail(f"scikit-image, scipy or numpy missing ({e}); install python3-skimage")

    src = os.path.join(args.data, "skimage_ihc.png")
    if not os.path.exists(src):
        src = os.path.join(args.shared, "ihc", "skimage_ihc.png")
    if not os.path.exists(src):
        lib.fail("skimage_ihc.png is neither in --data nor in --shared/ihc")
    os.makedirs(args.work, exist_ok=True)

    rgb = skimage.io.imread(src)[..., :3]
    dst = os.path.join(args.work, "ihc_dab.png")
    deconvolve(args.cli, src, dst)
    ours = skimage.io.imread(dst)
    failures = []
    if ours.shape != rgb.shape[:2] or ours.dtype != np.uint8:
        print(f"FAIL: map is {ours.shape} {ours.dtype}, expected {rgb.shape[:2]} uint8")
        sys.exit(1)

    reference = skimage.color.separate_stains(rgb, skimage.color.hdx_from_rgb)[..., 1]
    rho = spearmanr(block_means(ours, BLOCK), block_means(reference, BLOCK)).correlation
    saturated = float(np.mean(ours == 255))
    print(f"Spearman of {BLOCK}x{BLOCK} block means vs skimage DAB: {rho:.4f} (minimum {MIN_SPEARMAN})")
    print(f"saturated at 255: {100 * saturated:.3f} % (maximum {100 * MAX_SATURATED:.0f} %)")
    print(f"map mean {ours.mean():.2f}, zero pixels {100 * np.mean(ours == 0):.1f} %")
    if not rho >= MIN_SPEARMAN:
        failures.append(f"Spearman {rho:.4f} < {MIN_SPEARMAN}")
    if saturated > MAX_SATURATED:
        failures.append(f"saturated fraction {saturated:.3f} > {MAX_SATURATED}")

    # Glass: a white and a light neutral grey tile must give an all-zero map.
    glass = np.full((8, 8, 3), 255, np.uint8)
    glass[4:] = 228
    glass_src = os.path.join(args.work, "glass.png")
    glass_dst = os.path.join(args.work, "glass_dab.png")
    skimage.io.imsave(glass_src, glass, check_contrast=False)
    deconvolve(args.cli, glass_src, glass_dst)
    glass_max = int(skimage.io.imread(glass_dst).max())
    print(f"glass (255 and 228 grey) maximum importance: {glass_max}")
    if glass_max != 0:
        failures.append(f"glass maps to {glass_max}, not 0")

    for f in failures:
        print(f"FAIL: {f}")
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
