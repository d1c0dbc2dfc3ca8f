"""scalestaind delivers its derived series to every peer, or says why it cannot.

One daemon with two destinations, both DCMTK storescp processes the test starts before sending:
- "plain": storescp with no options, which accepts uncompressed transfer syntaxes only (the derived series
  are stored RLE/JPEG 2000/JPEG here): every derived instance of the slide arrives, decoded to an
  uncompressed syntax, with its SOP Instance UID, and its pixels decode (pydicom);
- "ctonly": storescp with an association configuration that accepts CT Image Storage only, so no context
  proposed for a VL Whole Slide Microscopy image: every entry for it ends failed at once (not retried,
  although retries would come after 1 s), with the reason in GET /api/v1/jobs/{id} ("deliveries"), in
  scalestain_outbox_failed_total{reason="no_presentation_context"} and in the log (event=send_failed
  state=failed).
A synthetic slide (`scalestain synth`) is sent by storescu; SIGTERM ends the daemon with 0.
"""
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402

JOB_TIMEOUT = 180
UNCOMPRESSED = ("1.2.840.10008.1.2.1", "1.2.840.10008.1.2")
CT_ONLY_CONFIG = """[[TransferSyntaxes]]
[Uncompressed]
TransferSyntax1 = LocalEndianExplicit
TransferSyntax2 = LittleEndianImplicit

[[PresentationContexts]]
[CT]
PresentationContext1 = CTImageStorage\\Uncompressed
PresentationContext2 = VerificationSOPClass\\Uncompressed

[[Profiles]]
[Default]
PresentationContexts = CT
"""


def start_storescp(procs, ae, port, out_dir, *options):
    lib.LoggedProcess(procs, ["storescp", "-aet", ae, *options, "-od", out_dir, str(port)])
    lib.wait_until(lambda: lib.run(["echoscu", "-aec", ae, "127.0.0.1", str(port)], check=False).returncode == 0,
                   30, f"storescp {ae} on port {port}")


def body(args, procs):
    lib.require_tools("storescu", "storescp", "echoscu")
    work = lib.fresh_dir(args.work)
    plain_port, ct_port = lib.free_port(), lib.free_port()
    plain_dir = lib.fresh_dir(os.path.join(work, "plain"))
    ct_dir = lib.fresh_dir(os.path.join(work, "ctonly"))
    config = os.path.join(work, "ct_only.cfg")
    with open(config, "w") as f:
        f.write(CT_ONLY_CONFIG)
    start_storescp(procs, "PLAIN", plain_port, plain_dir)
    start_storescp(procs, "CTONLY", ct_port, ct_dir, "-xf", config, "Default")

    slide = lib.synth(args.cli, os.path.join(work, "slide"), 700, 500, "--seed", "11")
    series = str(lib.read(slide[0], pixels=False).SeriesInstanceUID)
    storage = lib.fresh_dir(os.path.join(work, "storage"))
    settings = ["jobs.stable_seconds=1", "outbox.retry_initial_seconds=1", "outbox.retry_max_seconds=2",
                "destinations.plain.ae_title=PLAIN", "destinations.plain.host=127.0.0.1",
                f"destinations.plain.port={plain_port}",
                "destinations.ctonly.ae_title=CTONLY", "destinations.ctonly.host=127.0.0.1",
                f"destinations.ctonly.port={ct_port}"]
    daemon = lib.Daemon(args, procs, storage, settings=settings)
    lib.storescu(daemon.dicom_port, slide)
    job = daemon.wait_jobs_finished({series}, JOB_TIMEOUT)[series]
    with daemon.index() as db:
        derived = {r["sop_instance_uid"] for r in db.execute("SELECT sop_instance_uid FROM instances WHERE origin = 'derived'")}
    if not derived:
        lib.fail("no derived instance stored")

    def delivered():
        if daemon.metrics().get("scalestain_outbox_depth", 1) != 0:
            return None
        got = {}
        for p in lib.dicom_files(plain_dir):
            got[str(lib.read(p, pixels=False).SOPInstanceUID)] = p
        return set(derived) <= set(got) and got
    received = lib.wait_until(delivered, 90, f"{len(derived)} derived instances at the plain storescp and an empty "
                              "outbox", interval=0.5, log=daemon)
    for sop, path in received.items():
        ds = lib.read(path)
        syntax = str(ds.file_meta.TransferSyntaxUID)
        if syntax not in UNCOMPRESSED:
            lib.fail(f"{sop} arrived in {syntax}, which storescp's default does not accept")
        frames = int(getattr(ds, "NumberOfFrames", 1))
        pixels = ds.pixel_array
        if pixels.size != int(ds.Rows) * int(ds.Columns) * int(ds.SamplesPerPixel) * frames:
            lib.fail(f"{sop}: {pixels.size} decoded samples for {frames} frames of {ds.Columns}x{ds.Rows}")
    print(f"plain storescp: all {len(derived)} derived instances arrived uncompressed and decode")

    time.sleep(3)  # a retry would come after 1-2 s
    m = daemon.metrics()
    failed = m.get('scalestain_outbox_failed_total{reason="no_presentation_context"}', 0)
    if failed != len(derived):
        lib.fail(f"scalestain_outbox_failed_total{{reason=no_presentation_context}} is {failed}, expected "
                 f"{len(derived)}; metrics: " + str({k: v for k, v in m.items() if "outbox" in k or "send" in k}))
    if m.get("scalestain_send_failures_total", 0) != len(derived):
        lib.fail(f"{m.get('scalestain_send_failures_total')} send failures for {len(derived)} entries: retried")
    if lib.dicom_files(ct_dir):
        lib.fail("the CT-only storescp received something")
    raw = daemon.job(job["id"])["raw"]
    deliveries = {d["destination"]: d for d in raw.get("deliveries", [])}
    plain, ct = deliveries.get("plain"), deliveries.get("ctonly")
    if not plain or plain["sent"] != len(derived) or plain["failed"] or plain["pending"]:
        lib.fail(f"job deliveries to plain: {plain}, expected {len(derived)} sent")
    if not ct or ct["failed"] != len(derived) or ct["pending"] or "accepted no presentation context" not in ct["last_error"]:
        lib.fail(f"job deliveries to ctonly: {ct}, expected {len(derived)} failed with the reason")
    log = daemon.log(400)
    if not any("send_failed" in line and "state=failed" in line and "CTONLY" in line for line in log.splitlines()):
        lib.fail("no event=send_failed state=failed for CTONLY in the log:\n" + log[-2000:])
    print(f"CT-only storescp: {len(derived)} entries failed at once: {ct['last_error']}")
    if daemon.stop() != 0:
        lib.fail("scalestaind did not exit 0 after SIGTERM")


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
