"""scalestaind's receive-convert path, checked with tools that share no code with it: DCMTK's storescu sends,
dciodvfy checks the derived instances, pydicom reads their sizes, and the daemon's own HTTP API and logs are
compared against what was sent.

The daemon runs on free ports with a temporary storage folder and jobs.stable_seconds=1. Sent:
tests/data/dicom/w2d_jpeg.dicom (JPEG baseline) and a small synthetic slide (`scalestain synth`, JPEG, several
levels). Checked:
- every instance is acknowledged; each series becomes one job that ends done with derived series;
- the derived instances are in storage under their series, pass dciodvfy (no line starting "Error") and are
  DERIVED VL WSI;
- /metrics: instances received, jobs done, megapixels processed = the start levels' pixels (from pydicom);
- the same file sent again is answered success and stored once (event=instance_duplicate);
- a malformed instance (a letter in its Study Instance UID) is refused with 0xA900 (Data Set does not match
  SOP Class: not a PS3.5 UID) and a log line naming its SOP Instance UID, and counted under reason
  data_set_mismatch;
- /readyz is ready (storage, index, DICOM port); SIGTERM: exit 0, DICOM listening before HTTP, event=stopped
  last.
"""
import glob
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402

JOB_TIMEOUT = 180
CALLING_AE = "INGEST"


def check_derived(daemon, jobs, sources):
    """Checks each job's derived series; returns their files and the pixels of the start levels converted."""
    derived_files = []
    start_pixels = 0
    for job in jobs.values():
        lib.check(job["state"] == "done" and job["progress"] == 1 and job["error"] == "",
                  f"job {job['id']} did not finish cleanly: {job}")
        lib.check(len(job["derived"]) >= 1, f"job {job['id']} has no derived series")
        status, one = daemon.http(f"/api/v1/jobs/{job['id']}")
        lib.check(status == 200 and json.loads(one) == job["raw"], f"/api/v1/jobs/{job['id']} differs from the list: {one}")
        for uid in job["derived"]:
            files = glob.glob(os.path.join(daemon.storage, "instances", "*", uid, "*.dcm"))
            lib.check(len(files) >= 1, f"no stored files for derived series {uid}")
            levels = [lib.read(f, pixels=False) for f in files]
            for ds in levels:
                lib.check(ds.SOPClassUID == lib.WSI_SOP_CLASS and ds.ImageType[0] == "DERIVED",
                          f"{ds.SOPInstanceUID} is not a DERIVED VL WSI instance")
                lib.check(ds.SeriesInstanceUID == uid, f"{ds.SOPInstanceUID} filed under the wrong series")
            # The conversion deconvolves the start level: the source instances the Source Image Sequence
            # names (the derived series itself leaves that level out by default).
            referenced = {str(i.ReferencedSOPInstanceUID) for i in levels[0].get("SourceImageSequence", [])}
            start = [src for src in sources.values() if str(src.SOPInstanceUID) in referenced]
            lib.check(len(start) >= 1, f"derived series {uid}: Source Image Sequence names no sent instance")
            start_pixels += int(start[0].TotalPixelMatrixColumns) * int(start[0].TotalPixelMatrixRows)
            derived_files += files
    return derived_files, start_pixels


def body(args, procs):
    lib.require_tools("storescu", "echoscu", "dciodvfy")
    work = lib.fresh_dir(args.work)
    synth_files = lib.synth(args.cli, os.path.join(work, "synth"), 1200, 900, "--seed", "5", "--codec", "jpeg",
                            "--threads", "2")
    jpeg_file = os.path.join(args.data, "dicom", "w2d_jpeg.dicom")
    sent = [jpeg_file] + synth_files
    sources = {f: lib.read(f, pixels=False) for f in sent}

    # w2d_raw with one digit of its Study Instance UID turned into a letter: parsable, but not a valid UID.
    raw = os.path.join(args.data, "dicom", "w2d_raw.dicom")
    raw_ds = lib.read(raw, pixels=False)
    with open(raw, "rb") as f:
        data = f.read()
    study = raw_ds.StudyInstanceUID.encode()
    bad = os.path.join(work, "bad-study-uid.dcm")
    with open(bad, "wb") as f:
        f.write(data.replace(study, study[:-1] + b"x", 1))

    daemon = lib.Daemon(args, procs, os.path.join(work, "storage"),
                        settings=["jobs.stable_seconds=1", "jobs.threads_per_job=2"])
    status, ready = daemon.http("/readyz")
    lib.check(status == 200 and json.loads(ready) == {"ready": True, "failing": []}, f"/readyz: {status} {ready}")
    for files in ([jpeg_file], synth_files):
        lib.storescu(daemon.dicom_port, files, calling_ae=CALLING_AE)
    series_sent = {str(ds.SeriesInstanceUID) for ds in sources.values()}
    jobs = daemon.wait_jobs_finished(series_sent, JOB_TIMEOUT)
    lib.check(len(daemon.jobs()) == len(series_sent), f"jobs {daemon.jobs()} are not one per sent series")
    derived_files, start_pixels = check_derived(daemon, jobs, sources)
    for f in derived_files:
        errors = lib.dciodvfy_errors(f)
        lib.check(not errors, f"dciodvfy {os.path.basename(f)}: {errors}")

    metrics = daemon.metrics()
    received = metrics.get("scalestain_instances_received_total")
    lib.check(received == len(sent), f"instances received {received}, sent {len(sent)}")
    lib.check(metrics.get('scalestain_jobs{state="done"}') == 2, "scalestain_jobs{state=\"done\"} is not 2")
    mp = metrics.get("scalestain_megapixels_processed_total")
    lib.check(mp is not None and abs(mp - start_pixels / 1e6) < 1e-6,
              f"megapixels processed {mp}, the start levels hold {start_pixels / 1e6}")
    lib.check(metrics.get("scalestain_job_duration_seconds_count") == 2, "job duration not observed twice")

    # The same file again: success, stored once.
    jpeg_ds = sources[jpeg_file]
    lib.storescu(daemon.dicom_port, [jpeg_file], calling_ae=CALLING_AE)
    copies = glob.glob(os.path.join(daemon.storage, "instances", "*", jpeg_ds.SeriesInstanceUID, "*.dcm"))
    lib.check(len(copies) == 1, f"{len(copies)} stored copies of a re-sent instance")
    lib.check(daemon.logged("event=instance_duplicate", f"sop={jpeg_ds.SOPInstanceUID}"),
              "no event=instance_duplicate for the re-sent instance")

    # A malformed instance: refused with 0xA900, named in the log.
    r = lib.storescu(daemon.dicom_port, [bad], calling_ae=CALLING_AE, check=False)[0]
    lib.check("0xa900" in (r.stdout + r.stderr).lower() or r.returncode != 0,
              f"storescu did not report the refusal: {r.stdout}{r.stderr}")
    lib.wait_until(lambda: daemon.logged("event=instance_refused", f"sop={raw_ds.SOPInstanceUID}", "status=0xA900"),
                   10, "event=instance_refused naming the malformed instance", log=daemon)
    refused = daemon.metrics().get('scalestain_instances_refused_total{reason="data_set_mismatch"}')
    lib.check(refused == 1, f"the refusal is counted {refused} times under reason data_set_mismatch")
    lib.check(not glob.glob(os.path.join(daemon.storage, "instances", "*", raw_ds.SeriesInstanceUID)),
              "the refused instance was stored")

    code = daemon.stop()
    lib.check(code == 0, f"scalestaind exited {code} after SIGTERM")
    events = daemon.events()
    lib.check("dicom_listening" in events and "http_listening" in events and
              events.index("dicom_listening") < events.index("http_listening"),
              "DICOM did not start listening before HTTP")
    lib.check(events and events[-1] == "stopped", f"the last event is not stopped: {events[-3:]}")


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
