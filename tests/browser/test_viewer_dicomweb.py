"""A derived Scale Stain series in dicom-microscopy-viewer (the library behind Slim), served by Orthanc's
DICOMweb plugin or (--server scalestaind) by the daemon's own /dicom-web, as a person would see it in
Chromium.

synth -> convert (--codec CODEC when given, else the CLI's default) -> upload of the source and derived
instances to Orthanc (POST /instances; Debian's Orthanc with orthanc-dicomweb), or with --server scalestaind
to a scalestaind by storescu (its jobs held back by jobs.stable_seconds, so it serves what was sent) ->
viewer_test.mjs, which
opens the page in Debian's Chromium through playwright-core, takes a screenshot and checks that the ground
truth's stained objects are bright and the background far from them dark (see viewer_test.mjs). The
screenshot is kept as WORK/viewer-<series folder>.png.

Run: /usr/bin/python3 tests/browser/test_viewer_dicomweb.py --cli BUILD/scalestain --work DIR
     [--codec j2k|rle|jpegls|uncompressed|jpeg] [--series sensitivity-NAME] [--server orthanc|scalestaind]
Needs `npm ci` in tests/browser (deploy/install-deps.sh runs it) and the chromium and orthanc-dicomweb
packages (scalestaind: storescu instead of orthanc-dicomweb); a missing one fails the test.
"""
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "integration"))
import daemon_testlib as lib  # noqa: E402
import orthanc_viewer_testlib as vlib  # noqa: E402

WIDTH, HEIGHT, SEED = 2048, 1536, 5
CHROMIUM = vlib.CHROMIUM
NODE_TIMEOUT = 150


def body(args, procs):
    plugins = vlib.require_orthanc("dicomweb") if args.server == "orthanc" else []
    node = vlib.require_browser(HERE, "playwright-core", "dicom-microscopy-viewer", "dicomweb-client")
    work = lib.fresh_dir(args.work)
    started = time.monotonic()
    slide = vlib.Slide(args.cli, work, args.codec, WIDTH, HEIGHT, SEED)
    if args.server == "orthanc":
        orthanc = vlib.PluginOrthanc(procs, work, plugins)
        orthanc.upload(slide.all_files())
        dicomweb_url = orthanc.url
    else:
        dicomweb_url = vlib.daemon_dicomweb(args, procs, work, slide.all_files())
    print(f"slide made, converted and uploaded to {args.server} in {time.monotonic() - started:.1f} s "
          f"(codec {args.codec or 'CLI default'})")
    chosen = [d for d in slide.derived if not args.series or os.path.basename(d["folder"]) == args.series]
    if not chosen:
        lib.fail(f"no derived series {args.series}; there are "
                 f"{[os.path.basename(d['folder']) for d in slide.derived]}")
    failures = []
    # By default the series with the most levels (the highest sensitivity), as a person would open first.
    for series in chosen if args.series else [max(chosen, key=lambda d: len(d["levels"]))]:
        name = os.path.basename(series["folder"])
        screenshot = os.path.join(work, f"viewer-{name}.png")
        cmd = [node, os.path.join(HERE, "viewer_test.mjs"), "--orthanc", dicomweb_url, "--study", slide.study_uid,
               "--series", series["uid"], "--truth", os.path.join(slide.source_dir, "ground_truth.json"),
               "--width", str(WIDTH), "--height", str(HEIGHT),
               "--map-width", str(series["levels"][0].TotalPixelMatrixColumns),
               "--map-height", str(series["levels"][0].TotalPixelMatrixRows), "--screenshot", screenshot,
               "--chromium", CHROMIUM, "--timeout", str(NODE_TIMEOUT - 30)]
        t0 = time.monotonic()
        r = lib.run(cmd, timeout=NODE_TIMEOUT, check=False, cwd=HERE)
        print(f"--- viewer on {name} ({time.monotonic() - t0:.1f} s):\n{r.stdout.rstrip()}\n{r.stderr.rstrip()}")
        if r.returncode != 0:
            failures.append(f"{name} (codec {args.codec or 'CLI default'}): the viewer's screenshot {screenshot} "
                            "fails the pixel checks (see above)")
    if failures:
        lib.fail("\n  ".join(failures))


if __name__ == "__main__":
    lib.run_test(body, vlib.parse_args())
