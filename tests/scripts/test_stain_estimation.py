#!/usr/bin/env python3
"""Stain vectors estimated per slide (`--estimate-vectors`, Macenko et al. 2009) and the median gate's floor
from the slide's own noise (`--gate-floor auto`): on forward-model images whose truth is known, and the same
table on the real and synthetic inputs.

Forward model: hematoxylin and DAB concentration maps drawn with known objects (hematoxylin-only nuclei, faint
DAB objects of peak 0.14-0.22 OD, strong ones of 0.4-1.0, many on a nucleus as Ki-67 is, a pale hematoxylin
background), rendered by Beer-Lambert, I = 255 * 10^-(c_H * h + c_D * d), with true vectors h, d rotated 5-15
degrees away from the H-DAB preset's, 1 grey level of sensor noise, and JPEG-compressed (quality 90-95, 4:2:0)
as a scanner delivers them; mapped by `scalestain deconvolve` (the whole-image path).

Required on every forward-model image with --estimate-vectors --gate-floor auto:
  - each estimated vector within 3 degrees of the true one (the vectors the note on stderr prints);
  - crosstalk: the DAB map's mean grey level in hematoxylin-only nuclei (true c_H >= 0.3, more than 8 px from
    any DAB) at most 3;
  - the measures of test_importance_gate.py (scalestain_testlib.measure) against the true DAB concentration:
    faint objects kept >= 80 %, strong >= 95 %, far field non-zero <= 1 %, overview <= 2x the objects'.
Also reported: the same with the preset's vectors (the default), and the DAB map's error against the true
concentration (mean |map - 255 (c_D - floor) / (od_full - floor)| over the objects' pixels, in grey levels).

The same four measures (against scikit-image's rgb2hed DAB, as test_importance_gate.py measures them) are
printed as a table for the Ki-67 scan (tests/data/ihc, through OrthancWSIDicomizer and `scalestain convert
--keep-start-level`), tests/data/skimage_ihc.png (`deconvolve`) and the synthetic H-DAB slide (`scalestain
synth`, `convert`), for the default, --estimate-vectors, --gate-floor auto and both. There the targets are
checked for both estimates; the misses listed in SHORTFALLS are the known ones (docs/method.md says why):
they are printed, not failed, and any other miss fails. Run with --table to print the tables as markdown.
"""
import math
import os
import re
import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scalestain_testlib as lib  # noqa: E402

PRESET_H = (0.650, 0.704, 0.286)
PRESET_D = (0.268, 0.570, 0.776)
OD_FULL = 1.2
MAX_ANGLE, MAX_CROSSTALK = 3.0, 3.0
SIZE = 1024
# name: (hematoxylin turned by degrees towards a direction, DAB likewise, JPEG quality, seed)
FORWARD = {
    "forward A (H 8 deg to red, DAB 12 deg to blue, q92)": ((8, (1, 0, 0)), (12, (0, 0, 1)), 92, 1),
    "forward B (H 15 deg to green, DAB 5 deg to red, q90)": ((15, (0, 1, 0)), (5, (1, 0, 0)), 90, 2),
    "forward C (H 5 deg to blue, DAB 10 deg to green, q95)": ((5, (0, 0, 1)), (10, (0, 1, 0)), 95, 3),
}
ESTIMATED = ("--estimate-vectors", "--gate-floor", "auto")
MAPPINGS = {
    "default (preset vectors, floor 0.09)": (),
    "--estimate-vectors": ("--estimate-vectors",),
    "--gate-floor auto": ("--gate-floor", "auto"),
    "--estimate-vectors --gate-floor auto": ESTIMATED,
}
# (input, mapping, measure) misses measured and explained in docs/method.md.
SHORTFALLS = {
    ("skimage_ihc.png", "--estimate-vectors", "faint"),
    ("skimage_ihc.png", "--estimate-vectors --gate-floor auto", "faint"),
    ("Ki-67 qupath_OS-2-ndpi", "--estimate-vectors", "far"),
    ("Ki-67 qupath_OS-2-ndpi", "--estimate-vectors", "overview"),
    ("synthetic H-DAB slide (scalestain synth)", "--estimate-vectors", "overview"),
}


def unit(v):
    import numpy as np
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def turned(v, towards, degrees):
    """v turned by `degrees` in the plane of v and `towards`, towards it."""
    import numpy as np
    u = unit(v)
    w = unit(np.asarray(towards, float) - np.dot(towards, u) * u)
    t = math.radians(degrees)
    return unit(u * math.cos(t) + w * math.sin(t))


def angle(a, b):
    import numpy as np
    return math.degrees(math.acos(min(1.0, abs(float(np.dot(unit(a), unit(b)))))))


def discs(shape, rng, count, radius, peak, avoid=None):
    """A concentration map of `count` elliptic objects (radius range px, peak range OD), flat inside 65 % of
    the radius, ramping to 0 at the edge; with `avoid`, centres are kept off its non-zero pixels."""
    import numpy as np
    out = np.zeros(shape)
    h, w = shape
    placed = 0
    while placed < count:
        y, x = int(rng.integers(20, h - 20)), int(rng.integers(20, w - 20))
        if avoid is not None and avoid[y, x] > 0:
            continue
        ry, rx = rng.uniform(*radius), rng.uniform(*radius)
        p = rng.uniform(*peak)
        r = int(math.ceil(max(ry, rx))) + 1
        y0, y1, x0, x1 = max(0, y - r), min(h, y + r + 1), max(0, x - r), min(w, x + r + 1)
        yy, xx = np.mgrid[y0:y1, x0:x1]
        d = np.sqrt(((yy - y) / ry) ** 2 + ((xx - x) / rx) ** 2)
        c = p * np.clip((1.0 - d) / 0.35, 0.0, 1.0)
        out[y0:y1, x0:x1] = np.maximum(out[y0:y1, x0:x1], c)
        placed += 1
    return out


def forward_image(spec, path):
    """Renders one forward-model image to the JPEG `path`; returns (true h, true d, c_H, c_D)."""
    import numpy as np
    from PIL import Image
    (h_turn, h_dir), (d_turn, d_dir), quality, seed = spec
    h, d = turned(PRESET_H, h_dir, h_turn), turned(PRESET_D, d_dir, d_turn)
    rng = np.random.default_rng(seed)
    shape = (SIZE, SIZE)
    yy, xx = np.mgrid[0:SIZE, 0:SIZE]
    # Tissue over the left 7/8, glass on the right: a pale, slowly varying hematoxylin background.
    tissue = xx < SIZE * 7 // 8
    c_h = np.where(tissue, 0.06 + 0.03 * np.sin(yy / 97.0) * np.cos(xx / 131.0), 0.0)
    nuclei = discs(shape, rng, 700, (5, 9), (0.3, 0.8)) * tissue
    c_h = np.maximum(c_h, nuclei)
    strong = discs(shape, rng, 60, (6, 14), (0.4, 1.0))
    faint = discs(shape, rng, 60, (6, 14), (0.14, 0.22), avoid=strong)
    c_d = np.maximum(strong, faint) * tissue
    # Half the hematoxylin-only nuclei are far from any DAB: the crosstalk is read there.
    od = c_h[..., None] * h + c_d[..., None] * d
    rgb = 255.0 * np.power(10.0, -od) + rng.normal(0.0, 1.0, od.shape)
    Image.fromarray(np.clip(np.rint(rgb), 0, 255).astype(np.uint8)).save(path, quality=quality, subsampling=2)
    return h, d, c_h, c_d


def estimated_vectors(stderr):
    """(hematoxylin, dab) from the note `--estimate-vectors` prints; None when it fell back."""
    m = re.search(r"hematoxylin ([\d.]+),([\d.]+),([\d.]+) .*dab ([\d.]+),([\d.]+),([\d.]+)", stderr)
    if not m:
        return None
    v = [float(x) for x in m.groups()]
    return v[:3], v[3:]


def estimated_floor(stderr):
    m = re.search(r"gate floor ([\d.]+) (estimated|kept)", stderr)
    return float(m.group(1)) if m else None


def misses(m):
    """The measures of lib.measure's result `m` that miss their target."""
    out = []
    if m["faint_share"] < lib.MIN_FAINT_KEPT:
        out.append("faint")
    if m["strong_share"] < lib.MIN_STRONG_KEPT:
        out.append("strong")
    if m["far"] > lib.MAX_FAR:
        out.append("far")
    if m["overview"] > lib.MAX_OVERVIEW_RATIO * m["objects_overview"]:
        out.append("overview")
    return out


def row(label, m, extra=""):
    ratio = m["overview"] / max(m["objects_overview"], 1e-9)
    return (f"| {label} | {m['faint_kept']} of {m['faint']} | {m['strong_kept']} of {m['strong']} | "
            f"{100 * m['far']:.2f} % | {ratio:.2f}x |{extra}")


def deconvolve(cli, png, out, *extra):
    r = lib.run_cli(cli, "deconvolve", "--stain", "H-DAB", "--channel", "dab", *extra, png, out)
    import skimage.io
    return skimage.io.imread(out), r.stderr


def check_forward(fail, args, tables):
    import numpy as np
    from scipy import ndimage
    for name, spec in FORWARD.items():
        folder = lib.fresh_dir(os.path.join(args.work, "forward", str(spec[3])))
        jpg = os.path.join(folder, "slide.jpg")
        true_h, true_d, c_h, c_d = forward_image(spec, jpg)
        far_from_dab = ndimage.distance_transform_edt(c_d < 0.02) > lib.FAR_PX
        h_only = (c_h >= 0.3) & far_from_dab
        fail.check(h_only.sum() > 5000, f"{name}: only {h_only.sum()} hematoxylin-only pixels")
        lines = [f"{name}: true vectors hematoxylin {np.round(true_h, 4).tolist()} ({angle(true_h, PRESET_H):.1f} "
                 f"degrees from the preset's), dab {np.round(true_d, 4).tolist()} ({angle(true_d, PRESET_D):.1f})",
                 "", "| mapping | faint kept | strong kept | far field non-zero | overview vs objects | "
                 "H angle to truth | DAB angle to truth | crosstalk (grey levels) | error vs truth (grey levels) |",
                 "|---|---|---|---|---|---|---|---|---|"]
        for label, extra in MAPPINGS.items():
            importance, stderr = deconvolve(args.cli, jpg, os.path.join(folder, "map.png"), *extra)
            m = lib.measure(f"{name}, {label}", importance, c_d)
            vectors = estimated_vectors(stderr) if "--estimate-vectors" in extra else (PRESET_H, PRESET_D)
            floor = estimated_floor(stderr) if "auto" in extra else 0.09
            crosstalk = float(importance[h_only].mean())
            in_objects = c_d >= lib.OBJECT_OD
            want = np.clip(255.0 * (c_d - (floor or 0.09)) / (OD_FULL - (floor or 0.09)), 0, 255)
            error = float(np.abs(importance[in_objects].astype(float) - want[in_objects]).mean())
            angles = (angle(vectors[0], true_h), angle(vectors[1], true_d)) if vectors else (float("nan"),) * 2
            lines.append(row(label, m, f" {angles[0]:.1f} | {angles[1]:.1f} | {crosstalk:.2f} | {error:.1f} |"))
            print(f"{name}, {label}: angles to the truth {angles[0]:.2f}, {angles[1]:.2f} degrees; floor {floor}; "
                  f"crosstalk {crosstalk:.2f} grey levels; error {error:.1f}")
            if extra != ESTIMATED:
                continue
            fail.check(vectors is not None, f"{name}: the estimate fell back: {stderr.strip()}")
            fail.check(max(angles) <= MAX_ANGLE, f"{name}: estimated vectors {angles} degrees from the truth")
            fail.check(crosstalk <= MAX_CROSSTALK, f"{name}: crosstalk {crosstalk:.2f} grey levels")
            for miss in misses(m):
                fail.check(False, f"{name}, {label}: {miss} misses its target")
        tables.append("\n".join(lines))


def check_real(fail, name, mapper, od, tables):
    lines = [f"{name}", "", "| mapping | faint kept | strong kept | far field non-zero | overview vs objects | "
             "floor |", "|---|---|---|---|---|---|"]
    for label, extra in MAPPINGS.items():
        importance, stderr = mapper(*extra)
        m = lib.measure(f"{name}, {label}", importance, od)
        floor = estimated_floor(stderr) if "auto" in extra else 0.09
        lines.append(row(label, m, f" {floor:.3f} |" if floor is not None else " ? |"))
        if not extra:
            continue
        for miss in misses(m):
            if (name, label, miss) in SHORTFALLS:
                print(f"known shortfall: {name}, {label}: {miss} misses its target (docs/method.md)")
            else:
                fail.check(False, f"{name}, {label}: {miss} misses its target")
    tables.append("\n".join(lines))


def check_recorded(fail, args, folder):
    """A conversion with both estimates records the vectors and the floor it used, and where they came from,
    in the private block (dicom/PRIVATE_TAGS.md), and `scalestain info` prints them; the same files for any
    thread count; one without records no source."""
    import numpy as np
    import pydicom
    out = os.path.join(args.work, "recorded")
    stderr = lib.convert(args.cli, [folder], out, *ESTIMATED).stderr
    vectors, floor = estimated_vectors(stderr), estimated_floor(stderr)
    angles = [float(a) for a in re.findall(r"\(([\d.]+) degrees from the preset's\)", stderr)]
    if not fail.check(vectors is not None and floor is not None and len(angles) == 2,
                      f"no estimate noted: {stderr.strip()[-400:]}"):
        return
    derived = [f for f in lib.dicom_files(out) if os.sep + "sensitivity-" in f]
    block = lib.private_block(pydicom.dcmread(derived[0], stop_before_pixels=True))
    fail.check(block.get(0x0F) == "estimated" and block.get(0x11) == "estimated",
               f"sources recorded: {block.get(0x0F)}, {block.get(0x11)}")
    rows = np.asarray(lib.as_list(block[0x03]), float).reshape(3, 3)
    fail.check(np.allclose(rows[0], vectors[0], atol=6e-5) and np.allclose(rows[1], vectors[1], atol=6e-5),
               f"recorded vectors {rows[:2].tolist()} are not the estimated {vectors}")
    fail.check(abs(float(block[0x05]) - floor) < 6e-4, f"recorded floor {block[0x05]}, estimated {floor}")
    fail.check(np.allclose(lib.as_list(block[0x10]), angles, atol=0.06),
               f"recorded angles {block.get(0x10)}, noted {angles}")
    info = lib.run_cli(args.cli, "info", out).stdout
    fail.check("vectors: estimated" in info and "degrees from the preset's" in info and "(floor estimated)" in info,
               f"scalestain info does not print the estimates:\n{info}")
    # The estimate reads a fixed sample: --threads 1 and 2 give byte-identical files.
    trees = []
    for threads in ("1", "2"):
        tree = os.path.join(args.work, f"threads-{threads}")
        lib.convert(args.cli, [folder], tree, *ESTIMATED, "--threads", threads, "--content-datetime", "20240229123456")
        trees.append({os.path.relpath(p, tree): open(p, "rb").read() for p in lib.dicom_files(tree)})
    fail.check(trees[0] and trees[0] == trees[1], "--threads 1 and 2 give different files with the estimates")
    plain = os.path.join(args.work, "plain")
    lib.convert(args.cli, [folder], plain)
    derived = [f for f in lib.dicom_files(plain) if os.sep + "sensitivity-" in f]
    block = lib.private_block(pydicom.dcmread(derived[0], stop_before_pixels=True))
    fail.check(0x0F not in block and 0x10 not in block and 0x11 not in block,
               "a conversion without an estimate records a source")


def main():
    table_only = "--table" in sys.argv
    if table_only:
        sys.argv.remove("--table")
    args = lib.parse_args()
    lib.require_modules()
    try:
        import numpy as np  # noqa: F401
        import skimage.color  # noqa: F401
        import skimage.io
        from scipy import ndimage  # noqa: F401
    except ImportError as e:
        lib.fail(f"scikit-image or scipy missing ({e}); install python3-skimage")
    lib.require_command(args.cli, "synth")
    fail = lib.Failures()
    tables = []
    check_forward(fail, args, tables)

    png = os.path.join(args.data, "skimage_ihc.png")

    def png_map(*extra):
        return deconvolve(args.cli, png, os.path.join(lib.fresh_dir(os.path.join(args.work, "png")), "map.png"),
                          *extra)

    check_real(fail, "skimage_ihc.png", png_map, lib.reference_od(skimage.io.imread(png)[..., :3]), tables)

    def slide_mapper(folder, out, size):
        def mapper(*extra):
            r = lib.convert(args.cli, [folder], out, "--keep-start-level", *extra)
            for levels in lib.derived_pyramids(out).values():
                start = lib.assemble(levels[0])[0]
                if start.shape == size:
                    return start, r.stderr
            lib.fail(f"no derived pyramid of {out} starts at the base level's {size}")
        return mapper

    folder = lib.ki67_scan_dicom(fail, args)
    base = lib.assemble(lib.source_levels([folder])[0])[0]
    check_real(fail, "Ki-67 qupath_OS-2-ndpi", slide_mapper(folder, os.path.join(args.work, "ki67-map"),
                                                            base.shape[:2]), lib.reference_od(base), tables)
    check_recorded(fail, args, folder)

    slide = lib.fresh_dir(os.path.join(args.work, "synth"))
    lib.run_cli(args.cli, "synth", "--out", slide, "--width", "2048", "--height", "1024", "--seed", "5",
                "--density", "80", "--dab-strength", "0.14,0.5", "--dab-radius", "5,15")
    synth_base = lib.assemble(lib.source_levels([slide])[0])[0]
    check_real(fail, "synthetic H-DAB slide (scalestain synth)",
               slide_mapper(slide, os.path.join(args.work, "synth-map"), synth_base.shape[:2]),
               lib.reference_od(synth_base), tables)
    if table_only:
        print("\n\n".join(tables))
    fail.finish()


if __name__ == "__main__":
    main()
